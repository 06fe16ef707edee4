"""Recorded mocap takes: Motive CSV exports and the project's own take files (.npz).

A :class:`Take` is a sequence of frames, each a timestamp and the (M, 3) unlabeled marker
positions in the robot's world frame [m], optionally with the funnel position per frame.

The project's take file is an ``.npz`` with ``format = "juggle-take-1"``, ``t`` (F,) [s],
``markers`` (F, M, 3) [m] padded with NaN, and optionally ``funnel`` (F, 3) [m].

Motive CSV exports (format 1.2x): line 1 is metadata (``Format Version,...,Length Units,Meters,
...``), then header rows ``Type``, ``Name``, ``ID``, a row of ``Position``/``Rotation`` and the
column row ``Frame,Time (Seconds),X,Y,Z,...``, then one row per frame with empty cells where a
marker is not seen. Every ``Marker`` position column triple is read as an unlabeled point; a
``Rigid Body`` named ``funnel`` (markers on the robot's funnel, streamed as a rigid body) is
read as the funnel position, which the tracker needs to see robot catches. Motive's default is
Y up; :func:`read_take` converts to the z-up world with ``up_axis``, then
applies a yaw and an offset.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from juggle.errors import JuggleError

TAKE_FORMAT = "juggle-take-1"
_UNITS = {"meters": 1.0, "centimeters": 0.01, "millimeters": 0.001}
# Y-up (Motive) to Z-up: (x, y, z) -> (x, -z, y), a proper rotation.
_Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


class TakeError(JuggleError):
    """A take file is missing, malformed or truncated; the message names the file and line."""


@dataclass(frozen=True)
class Take:
    """Frames of a recorded take.

    Attributes:
        t: (F,) frame times [s]. markers: F arrays (M_i, 3) [m] in the world frame.
        funnel: (F, 3) funnel origin [m] or None. source: where it came from.
    """

    t: np.ndarray
    markers: tuple[np.ndarray, ...]
    funnel: np.ndarray | None
    source: str

    def __len__(self) -> int:
        return int(self.t.size)


def world_transform(up_axis: str = "z", yaw_deg: float = 0.0,
                    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    """(4, 4) transform from capture coordinates to the world: up axis, then yaw, then offset."""
    if up_axis not in ("y", "z"):
        raise TakeError(f"up axis {up_axis!r}: must be 'y' or 'z'")
    r = _Y_UP if up_axis == "y" else np.eye(3)
    c, s = np.cos(np.deg2rad(yaw_deg)), np.sin(np.deg2rad(yaw_deg))
    yaw = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    t = np.eye(4)
    t[:3, :3] = yaw @ r
    t[:3, 3] = offset
    return t


FUNNEL_BODY = "funnel"  # the rigid body of a Motive export that is the robot's funnel


def read_take(path: str | Path, up_axis: str | None = None, yaw_deg: float = 0.0,
              offset: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> Take:
    """Read a Motive CSV export (``.csv``, default up axis y) or a take file (``.npz``, z)."""
    p = Path(path)
    if not p.is_file():
        raise TakeError(f"{p}: no such take file")
    suffix = p.suffix.lower()
    if suffix == ".csv":
        take = read_motive_csv(p)
        default_up = "y"
    elif suffix == ".npz":
        take = read_take_npz(p)
        default_up = "z"
    else:
        raise TakeError(f"{p}: unknown take format (expected a Motive .csv or a .npz take)")
    tf = world_transform(up_axis or default_up, yaw_deg, offset)
    if np.allclose(tf, np.eye(4)):
        return take
    r, d = tf[:3, :3], tf[:3, 3]
    markers = tuple(m @ r.T + d for m in take.markers)
    funnel = None if take.funnel is None else take.funnel @ r.T + d
    return Take(take.t, markers, funnel, take.source)


def read_motive_csv(path: Path) -> Take:
    """Parse a Motive CSV export into a take in capture coordinates (no axis conversion)."""
    try:
        with path.open(newline="") as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise TakeError(f"{path}: cannot read: {exc}") from None
    if not rows or not rows[0] or rows[0][0].strip() != "Format Version":
        raise TakeError(f"{path}:1: not a Motive CSV export (expected 'Format Version,...')")
    meta = {rows[0][i].strip(): rows[0][i + 1].strip() for i in range(0, len(rows[0]) - 1, 2)}
    scale = _UNITS.get(meta.get("Length Units", "Meters").lower())
    if scale is None:
        raise TakeError(f"{path}:1: unknown length unit {meta.get('Length Units')!r}")
    header: dict[str, list[str]] = {}
    kinds: list[str] | None = None
    columns: list[str] | None = None
    first_data = None
    for i, row in enumerate(rows[1:], start=1):
        cells = [c.strip() for c in row]
        if not any(cells):
            continue
        if cells[0] == "Frame":
            columns, first_data = cells, i + 1
            break
        label = cells[1] if len(cells) > 1 and cells[0] == "" else cells[0]
        if label in ("Type", "Name", "ID"):
            header[label] = cells
        elif "Position" in cells or "Rotation" in cells:
            kinds = cells
    if columns is None or first_data is None or "Type" not in header or kinds is None:
        raise TakeError(f"{path}: no header (expected rows Type, Name, ID, Position and "
                        "'Frame,Time (Seconds),X,Y,Z,...')")
    types = header["Type"]
    names = header.get("Name", [])
    triples = []
    funnel_at = None
    j = 2
    while j + 2 < len(columns):
        position = j < len(kinds) and kinds[j] == "Position" and columns[j:j + 3] == [
            "X", "Y", "Z"]
        kind = types[j] if j < len(types) else ""
        if position and kind == "Marker":
            triples.append(j)
            j += 3
        elif position and kind == "Rigid Body" and j < len(names) and \
                names[j] == FUNNEL_BODY and funnel_at is None:
            funnel_at = j
            j += 3
        else:
            j += 1
    times, markers, funnel = [], [], []
    width = len(columns)
    for i in range(first_data, len(rows)):
        row = rows[i]
        line = i + 1
        if not row or not any(c.strip() for c in row):
            continue
        if len(row) < width:
            raise TakeError(f"{path}:{line}: truncated row ({len(row)} of {width} columns)")
        try:
            t = float(row[1])
        except ValueError:
            raise TakeError(f"{path}:{line}: time {row[1]!r} is not a number") from None
        pts = []
        for j in triples:
            cells = row[j:j + 3]
            if all(c.strip() == "" for c in cells):
                continue
            try:
                pts.append([float(c) for c in cells])
            except ValueError:
                k = next(i for i, c in enumerate(cells) if not _is_float(c))
                raise TakeError(f"{path}:{line}: column {j + k + 1}: {cells[k]!r} is not a "
                                "number") from None
        times.append(t)
        markers.append(np.array(pts, dtype=float).reshape(-1, 3) * scale)
        if funnel_at is not None:
            cells = row[funnel_at:funnel_at + 3]
            try:
                funnel.append([float(c) * scale for c in cells])
            except ValueError:  # not tracked in this frame
                funnel.append([np.nan] * 3)
    f = np.array(funnel, dtype=float).reshape(-1, 3) if funnel_at is not None else None
    return Take(np.array(times, dtype=float), tuple(markers), f, str(path))


def write_motive_csv(path: str | Path, t: np.ndarray, markers: dict[str, np.ndarray],
                     funnel: np.ndarray | None = None, take_name: str = "take") -> Path:
    """Write a Motive 1.23 CSV export (meters, Y up, as Motive's default) of world-frame
    (z up) data: ``markers`` name -> (F, 3) [m] with NaN where the marker is not seen (one
    column triple each, as Motive exports unlabeled markers), ``funnel`` (F, 3) [m] as the
    rigid body ``funnel`` (orientation identity). :func:`read_take` reads it back."""
    p = Path(path)
    to_yup = np.linalg.inv(_Y_UP)
    rate = 1.0 / float(np.median(np.diff(t))) if len(t) > 1 else 100.0
    names = list(markers)
    head_type, head_name, head_id, head_kind, cols = ["", "Type"], ["", "Name"], ["", "ID"], \
        ["", ""], ["Frame", "Time (Seconds)"]
    if funnel is not None:
        head_type += ["Rigid Body"] * 7
        head_name += [FUNNEL_BODY] * 7
        head_id += ["1"] * 7
        head_kind += ["Rotation"] * 4 + ["Position"] * 3
        cols += ["X", "Y", "Z", "W", "X", "Y", "Z"]
    for k, n in enumerate(names):
        head_type += ["Marker"] * 3
        head_name += [n] * 3
        head_id += [f"1:{k + 1}"] * 3
        head_kind += ["Position"] * 3
        cols += ["X", "Y", "Z"]
    cap = [to_yup @ np.asarray(markers[n], dtype=float).T for n in names]
    fun = None if funnel is None else to_yup @ np.asarray(funnel, dtype=float).T
    try:
        with p.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["Format Version", "1.23", "Take Name", take_name, "Capture Frame Rate",
                        f"{rate:.6f}", "Export Frame Rate", f"{rate:.6f}", "Length Units",
                        "Meters", "Coordinate Space", "Global"])
            w.writerow([])
            for row in (head_type, head_name, head_id, head_kind, cols):
                w.writerow(row)
            for i, ti in enumerate(t):
                row = [str(i), f"{ti:.6f}"]
                if fun is not None:
                    ok = np.isfinite(fun[:, i]).all()
                    row += ["0", "0", "0", "1"] if ok else [""] * 4
                    row += [f"{v:.6f}" for v in fun[:, i]] if ok else [""] * 3
                for c in cap:
                    v = c[:, i]
                    row += [f"{x:.6f}" for x in v] if np.isfinite(v).all() else ["", "", ""]
                w.writerow(row)
    except OSError as exc:
        raise TakeError(f"{p}: cannot write: {exc}") from None
    return p


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def read_take_npz(path: Path) -> Take:
    """Read the project's take file."""
    try:
        with np.load(path, allow_pickle=False) as data:
            fmt = str(data["format"]) if "format" in data else ""
            if fmt != TAKE_FORMAT:
                raise TakeError(f"{path}: not a juggle take (format {fmt or 'missing'!r}, "
                                f"expected {TAKE_FORMAT!r})")
            t = np.asarray(data["t"], dtype=float)
            raw = np.asarray(data["markers"], dtype=float)
            funnel = np.asarray(data["funnel"], dtype=float) if "funnel" in data else None
    except TakeError:
        raise
    except (OSError, ValueError, KeyError) as exc:
        raise TakeError(f"{path}: cannot read the take: {exc}") from None
    if raw.ndim != 3 or raw.shape[0] != t.size or raw.shape[2] != 3:
        raise TakeError(f"{path}: markers of shape {raw.shape} do not match {t.size} frames")
    if funnel is not None and funnel.shape != (t.size, 3):
        raise TakeError(f"{path}: funnel of shape {funnel.shape} does not match {t.size} frames")
    markers = tuple(frame[np.isfinite(frame).all(axis=1)] for frame in raw)
    return Take(t, markers, funnel, str(path))


def write_take_npz(path: str | Path, t: np.ndarray, markers: list[np.ndarray] | tuple,
                   funnel: np.ndarray | None = None) -> Path:
    """Write frames (times (F,), F marker arrays (M_i, 3)) as a take file; returns the path."""
    p = Path(path)
    width = max((len(m) for m in markers), default=0)
    raw = np.full((len(markers), width, 3), np.nan)
    for i, m in enumerate(markers):
        raw[i, : len(m)] = m
    arrays: dict[str, Any] = {"format": np.array(TAKE_FORMAT), "t": np.asarray(t, dtype=float),
                              "markers": raw}
    if funnel is not None:
        arrays["funnel"] = np.asarray(funnel, dtype=float)
    p.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(p, **arrays)
    return p
