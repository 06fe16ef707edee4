"""The decoder against the NatNet SDK's own sample client: the 251 frames it printed for the
captured session decode to the same ids, counts, positions, poses, flags, time stamps and
latencies, at the precision it printed (%3.2f)."""

from decimal import ROUND_HALF_UP, Decimal

import pytest

from juggle.hardware.natnet.frame import LABELED_MODEL_SOLVED, LABELED_OCCLUDED, LABELED_PC_SOLVED
from juggle.hardware.natnet.protocol import Version
from juggle.hardware.natnet.receiver import MarkerSource, Receiver

from .conftest import fixture_path
from .sample_client import parse


def f2(x: float) -> str:
    """%3.2f as the sample client (built with MSVC, on Windows) printed it: from 17
    significant digits, ties away from zero. Python's own rounding (exact binary, ties to even)
    differs for 14 time stamps such as 1356.125."""
    return str(Decimal(f"{float(x):.17g}").quantize(Decimal("0.01"), ROUND_HALF_UP))


@pytest.fixture(scope="module")
def printed():
    return parse(fixture_path("raw/SampleClient_output.txt").read_text())


@pytest.fixture(scope="module")
def decoded(traffic):
    """The whole capture through one receiver, as the client would see it (the server info
    comes first and gives the version and the clock). The sample client asked twice, a
    DISCOVERY and then a CONNECT: as the client does when it sends one, the replay expects
    the SERVERINFO that answers it."""
    rx = Receiver(source=MarkerSource.OTHER)
    frames = []
    for d in traffic:
        if d.payload[:2] in (b"\x00\x00", b"\x0e\x00"):  # CONNECT, DISCOVERY
            rx.expect_server_info(d.t)
        if (f := rx.handle(d.payload, d.t, d.src)) is not None:
            frames.append(f)
    return rx, {f.frame_number: f for f in frames}


def test_the_capture_decodes_whole(decoded, traffic):
    rx, frames = decoded
    c = rx.counts
    assert c.datagrams == len(traffic) == 550
    assert c.frames == len(frames) == 518
    assert c.dropped == 0 and c.missed == 0
    assert c.other == 550 - 518
    assert rx.version == Version(3, 0, 0, 0)
    assert rx.server_info.app_name == "Motive" and rx.clock_hz == 3312787
    assert rx.model_definitions is not None and rx.model_definitions.complete
    assert sorted(frames) == list(range(162734, 162734 + 518))


def test_printed_frames_match(printed, decoded):
    _, frames = decoded
    assert len(printed) == 251
    assert [p.frame_id for p in printed] == list(range(162734, 162734 + 251))
    for p in printed:
        got = frames[p.frame_id]
        f = got.frame
        assert p.counts == {"Other Markers": len(f.other_markers),
                            "Rigid Bodies": len(f.rigid_bodies), "Skeletons": len(f.skeletons),
                            "Labeled Markers": len(f.labeled), "Force Plate": len(f.force_plates),
                            "Device": len(f.devices)}, p.frame_id
        assert p.timestamp == f2(got.timestamp)
        assert p.timecode == f.timing.timecode_text()
        assert p.software_latency == f2(got.software_latency * 1e3)
        assert p.system_latency == f2(got.latency * 1e3)
        assert p.other == [tuple(map(f2, xyz)) for xyz in got.markers]
        for want, rb in zip(p.rigid_bodies, f.rigid_bodies, strict=True):
            assert (want["id"], want["error"], want["valid"]) == (rb.id, f2(rb.mean_error),
                                                                  int(rb.valid))
            assert want["pose"] == tuple(map(f2, [*rb.position, *rb.orientation]))
        for want, model, marker, rec in zip(p.labeled, f.model_ids, f.marker_ids, f.labeled,
                                            strict=True):
            params = int(rec["params"])
            assert want == {"model": model, "marker": marker,
                            "occluded": int(bool(params & LABELED_OCCLUDED)),
                            "pc_solved": int(bool(params & LABELED_PC_SOLVED)),
                            "model_solved": int(bool(params & LABELED_MODEL_SOLVED)),
                            "size": f2(rec["size"]), "pos": tuple(map(f2, rec["pos"]))}


def test_the_ball_is_the_unlabeled_marker(decoded):
    """The loose marker of the session (ModelID 0, MarkerID 50007) is what the mocap process
    gets by default; the legacy "other" list of this Motive holds the rigid body's markers."""
    _, frames = decoded
    first = frames[162734].frame
    assert first.unlabeled_markers().shape == (1, 3)
    assert [f2(v) for v in first.unlabeled_markers()[0]] == ["0.17", "1.51", "-0.84"]
    assert len(first.other_markers) == 5
