"""Parse what the NatNet SDK's sample client printed (raw/SampleClient_output.txt) into frames.

Its lines, per frame: ``FrameID : n``, ``Timestamp``, ``Software latency``, ``System latency``,
``Total client latency`` (clock-synchronised: not reproducible offline), ``Timecode``, ``Other
Markers [Count=n]`` and n ``Other Marker i : x<TAB>y<TAB>z``, ``Rigid Bodies [Count=n]`` with per
body ``Rigid Body [ID=i  Error=e  Valid=v]``, a header and ``x y z qx qy qz qw``, ``Skeletons``,
``Labeled Markers`` (ModelID, MarkerID, Occluded, PCSolved, ModelSolved, size, pos), ``Force
Plate`` and ``Device`` counts. Numbers are printed with %3.2f. Lines of the client's other
threads are interleaved anywhere and ignored.
"""

import re
from dataclasses import dataclass, field

NUM = r"(-?\d+(?:\.\d+)?)"


@dataclass
class PrintedFrame:
    frame_id: int
    timestamp: str = ""
    software_latency: str = ""
    system_latency: str = ""
    timecode: str = ""
    counts: dict[str, int] = field(default_factory=dict)
    other: list[tuple[str, str, str]] = field(default_factory=list)
    rigid_bodies: list[dict] = field(default_factory=list)
    labeled: list[dict] = field(default_factory=list)


_PATTERNS = {
    "timestamp": re.compile(rf"^Timestamp : {NUM}$"),
    "software_latency": re.compile(rf"^Software latency : {NUM} milliseconds$"),
    "system_latency": re.compile(rf"^System latency : {NUM} milliseconds$"),
    "timecode": re.compile(r"^Timecode : (\S+)$"),
}
_COUNT = re.compile(r"^(Other Markers|Rigid Bodies|Skeletons|Labeled Markers|Force Plate|"
                    r"Device) \[Count=(\d+)\]$")
_OTHER = re.compile(rf"^Other Marker (\d+) : {NUM}\t{NUM}\t{NUM}$")
_RB = re.compile(rf"^Rigid Body \[ID=(\d+)  Error={NUM}  Valid=(\d)\]$")
_POSE = re.compile(r"^\t" + r"\t".join([NUM] * 7) + "$")
_LABELED = re.compile(rf"^Labeled Marker \[ModelID=(\d+), MarkerID=(\d+), Occluded=(\d), "
                      rf"PCSolved=(\d), ModelSolved=(\d)\] \[size={NUM}\] "
                      rf"\[pos={NUM},{NUM},{NUM}\]$")


def parse(text: str) -> list[PrintedFrame]:
    frames: list[PrintedFrame] = []
    for line in text.splitlines():
        m = re.match(r"^FrameID : (\d+)$", line)
        if m:
            frames.append(PrintedFrame(int(m.group(1))))
            continue
        if not frames:
            continue
        f = frames[-1]
        for name, pattern in _PATTERNS.items():
            m = pattern.match(line)
            if m:
                setattr(f, name, m.group(1))
        if m := _COUNT.match(line):
            f.counts[m.group(1)] = int(m.group(2))
        elif m := _OTHER.match(line):
            assert int(m.group(1)) == len(f.other), line
            f.other.append(m.groups()[1:])
        elif m := _RB.match(line):
            f.rigid_bodies.append({"id": int(m.group(1)), "error": m.group(2),
                                   "valid": int(m.group(3)), "pose": None})
        elif (m := _POSE.match(line)) and f.rigid_bodies:
            f.rigid_bodies[-1]["pose"] = m.groups()
        elif m := _LABELED.match(line):
            g = m.groups()
            f.labeled.append({"model": int(g[0]), "marker": int(g[1]), "occluded": int(g[2]),
                              "pc_solved": int(g[3]), "model_solved": int(g[4]),
                              "size": g[5], "pos": g[6:9]})
    return frames
