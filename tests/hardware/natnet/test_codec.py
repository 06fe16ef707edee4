"""Encode then decode: every frame layout from NatNet 2.0 to 4.1, and the other messages the
encoder builds, come back as they went in (property tests; float32 values, as streamed)."""

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from juggle.hardware.natnet.encode import (
    encode_echo,
    encode_frame,
    encode_modeldef,
    encode_sender,
    encode_server_info,
    encode_text,
    marker_frame,
)
from juggle.hardware.natnet.frame import (
    LABELED_DTYPE,
    Analog,
    Asset,
    FrameTiming,
    MarkerSet,
    MocapFrame,
    RigidBody,
    Skeleton,
)
from juggle.hardware.natnet.messages import Echo, Sender, ServerInfo, Text, decode_message
from juggle.hardware.natnet.protocol import MessageId, NatNetError, Version

VERSIONS = [Version(*v) for v in [(2, 0), (2, 3), (2, 6), (2, 7), (2, 9), (2, 11), (3, 0),
                                  (3, 1), (4, 0), (4, 1), (4, 2)]]
SETTINGS = settings(max_examples=25, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])
f32 = st.floats(-100, 100, width=32, allow_nan=False)
i32 = st.integers(-(2**31), 2**31 - 1)
u32 = st.integers(0, 2**32 - 1)
u64 = st.integers(0, 2**64 - 1)
names = st.text(st.characters(blacklist_characters="\0", blacklist_categories=("Cs",)),
                max_size=12)


def points(max_n=6):
    return st.integers(0, max_n).flatmap(
        lambda n: st.lists(st.tuples(f32, f32, f32), min_size=n, max_size=n)).map(
        lambda p: np.array(p, dtype=float).reshape(-1, 3))


def rigid_body(version, asset=False):
    markers = points(3) if version < (3, 0) and not asset else st.just(np.zeros((0, 3)))
    error = f32 if version >= (2, 0) or asset else st.just(float("nan"))
    valid = st.booleans() if version >= (2, 6) or asset else st.just(True)
    return st.builds(lambda i, p, q, e, v, m: RigidBody(i, np.array(p), np.array(q), e, v, m),
                     i32, st.tuples(f32, f32, f32), st.tuples(f32, f32, f32, f32), error, valid,
                     markers)


def labeled(version, n_max=6, full=False):
    def build(rows):
        rec = np.zeros(len(rows), dtype=LABELED_DTYPE)
        for k, (i, p, size, params, residual) in enumerate(rows):
            rec[k] = (i, p, size, params if full or version >= (2, 6) else 0,
                      residual if full or version >= (3, 0) else np.nan)
        return rec
    row = st.tuples(i32, st.tuples(f32, f32, f32), f32, st.integers(0, 0x7FFF), f32)
    return st.lists(row, max_size=n_max).map(build)


def analog():
    channel = st.lists(f32, max_size=4).map(lambda v: np.array(v, dtype=float))
    return st.builds(lambda i, c: Analog(i, tuple(c)), i32, st.lists(channel, max_size=3))


@st.composite
def frames(draw, version):
    lists = {}
    lists["marker_sets"] = draw(st.lists(st.builds(MarkerSet, names, points()), max_size=3))
    lists["rigid_bodies"] = draw(st.lists(rigid_body(version), max_size=3))
    lists["skeletons"] = draw(st.lists(st.builds(
        lambda i, b: Skeleton(i, tuple(b)), i32, st.lists(rigid_body(version), max_size=2)),
        max_size=2)) if version >= (2, 1) else []
    lists["assets"] = draw(st.lists(st.builds(
        lambda i, b, m: Asset(i, tuple(b), m), i32, st.lists(rigid_body(version, True),
                                                             max_size=2),
        labeled(version, 3, full=True)), max_size=2)) if version >= (4, 1) else []
    lists["force_plates"] = draw(st.lists(analog(), max_size=2)) if version >= (2, 9) else []
    lists["devices"] = draw(st.lists(analog(), max_size=2)) if version >= (2, 11) else []
    hires = version >= (3, 0)
    timing = FrameTiming(
        draw(u32), draw(u32),
        draw(st.floats(0, 1e6) if version >= (2, 7) else f32.map(abs)),
        draw(u64) if hires else None, draw(u64) if hires else None, draw(u64) if hires else None,
        draw(u32) if version >= (4, 1) else None, draw(u32) if version >= (4, 1) else None,
        draw(st.integers(0, 0x7FFF)))
    lab = draw(labeled(version)) if version >= (2, 3) else np.zeros(0, dtype=LABELED_DTYPE)
    return MocapFrame(draw(i32), tuple(lists["marker_sets"]), draw(points()),
                      tuple(lists["rigid_bodies"]), tuple(lists["skeletons"]),
                      tuple(lists["assets"]), lab, tuple(lists["force_plates"]),
                      tuple(lists["devices"]), timing)


def assert_same(a, b, path="frame"):
    """Equal values, arrays compared element-wise (NaN equal to NaN)."""
    if dataclasses.is_dataclass(a):
        assert type(a) is type(b), path
        for f in dataclasses.fields(a):
            assert_same(getattr(a, f.name), getattr(b, f.name), f"{path}.{f.name}")
    elif isinstance(a, tuple):
        assert isinstance(b, tuple) and len(a) == len(b), path
        for k, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{path}[{k}]")
    elif isinstance(a, np.ndarray) and a.dtype.names:
        assert a.dtype == b.dtype, path
        for name in a.dtype.names:
            np.testing.assert_array_equal(a[name], b[name], err_msg=f"{path}.{name}")
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype or a.dtype.kind == b.dtype.kind == "f", path
        np.testing.assert_array_equal(a, b, err_msg=path)
    elif isinstance(a, float):
        assert a == b or (np.isnan(a) and np.isnan(b)), f"{path}: {a} != {b}"
    else:
        assert a == b, f"{path}: {a!r} != {b!r}"


@pytest.mark.parametrize("version", VERSIONS, ids=str)
def test_frame_round_trip(version):
    @SETTINGS
    @given(frames(version))
    def check(frame):
        raw = encode_frame(frame, version)
        assert_same(decode_message(raw, version), frame)
    check()


@SETTINGS
@given(st.integers(0, 2**31 - 1), points(20), st.floats(0, 1e5),
       st.tuples(u64, u64, u64))
def test_marker_frame_round_trip(number, markers, timestamp, ticks):
    """What the emitter sends: the markers come back as the unlabeled ones and as the legacy
    list, with their stamps."""
    frame = marker_frame(number, markers, timestamp, ticks)
    back = decode_message(encode_frame(frame), Version(3, 0))
    np.testing.assert_array_equal(back.unlabeled_markers(), markers)
    np.testing.assert_array_equal(back.other_markers, markers)
    assert (back.frame_number, back.timing.timestamp) == (number, timestamp)
    assert (back.timing.mid_exposure, back.timing.data_received, back.timing.transmit) == ticks


@SETTINGS
@given(names, st.tuples(*[st.integers(0, 255)] * 4), st.tuples(*[st.integers(0, 255)] * 4),
       st.one_of(st.none(), u64), st.integers(0, 65535), st.booleans(),
       st.tuples(*[st.integers(0, 255)] * 4))
def test_server_info_round_trip(name, app, natnet, clock_hz, port, multicast, group):
    name = name.encode()[:255].decode("utf-8", errors="ignore")
    info = ServerInfo(name, Version(*app), Version(*natnet))
    if clock_hz is not None:
        info = ServerInfo(name, Version(*app), Version(*natnet), clock_hz, port, multicast,
                          ".".join(map(str, group)))
    assert decode_message(encode_server_info(info), None) == info


@SETTINGS
@given(names, st.sampled_from([MessageId.CONNECT, MessageId.DISCOVERY]),
       st.one_of(st.none(), st.tuples(*[st.integers(1, 255)] * 4)))
def test_sender_round_trip(name, mid, requested):
    req = None if requested is None else Version(*requested)
    raw = encode_sender(mid, name, Version(4, 1), Version(4, 1), req)
    assert decode_message(raw, None) == Sender(mid, name, Version(4, 1), Version(4, 1), req)


@SETTINGS
@given(u64, st.one_of(st.none(), u64), names)
def test_echo_and_text_round_trip(stamp, ticks, text):
    assert decode_message(encode_echo(stamp, ticks), None) == Echo(stamp, ticks)
    for mid in (MessageId.REQUEST, MessageId.MESSAGESTRING):
        assert decode_message(encode_text(mid, text), None) == Text(mid, text)
    assert decode_message(encode_text(MessageId.KEEPALIVE), None) == Text(MessageId.KEEPALIVE)


@pytest.mark.parametrize("version", [Version(3, 0), Version(4, 0), Version(4, 1), Version(4, 2)],
                         ids=str)
def test_modeldef_round_trip(version):
    raw = encode_modeldef({"ball": ["m1", "m2"], "all": []}, version,
                          rigid_bodies=(("funnel", 3),))
    m = decode_message(raw, version)
    assert m.complete
    assert [(s.name, s.marker_names) for s in m.marker_sets] == [("ball", ("m1", "m2")),
                                                                 ("all", ())]
    assert [(b.name, b.id, b.parent_id) for b in m.rigid_bodies] == [("funnel", 3, -1)]
    assert (m.rigid_bodies[0].orientation is not None) == (version >= (4, 2))


def test_encoder_refuses_what_cannot_be_sent():
    with pytest.raises(NatNetError, match="NUL"):
        encode_modeldef({"a\0b": []})
    big = marker_frame(1, np.zeros((6000, 3)), 0.0)  # 6000 markers x 2 lists > 65535 bytes
    with pytest.raises(NatNetError, match="exceeds 65535"):
        encode_frame(big)
