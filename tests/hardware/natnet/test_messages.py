"""The single-message captures of Motive 2.1 / NatNet 3.0 decode to what they hold."""

import struct

import numpy as np
import pytest

from juggle.hardware.natnet.decode import decode_frame
from juggle.hardware.natnet.encode import encode_frame
from juggle.hardware.natnet.frame import LABELED_HAS_MODEL, LABELED_OCCLUDED, LABELED_UNLABELED
from juggle.hardware.natnet.messages import (
    Echo,
    Response,
    Sender,
    ServerInfo,
    Text,
    decode_message,
)
from juggle.hardware.natnet.modeldef import ModelDefinitions
from juggle.hardware.natnet.protocol import (
    NATNET_3,
    MessageId,
    NatNetError,
    PacketError,
    Version,
    pack_message,
    split_message,
)

from .conftest import packet


def test_frame():
    f = decode_message(packet("mocapframe_packet_v3.bin"), NATNET_3)
    assert f.frame_number == 162734
    assert f.marker_sets == () and f.skeletons == () and f.assets == ()
    assert f.other_markers.shape == (5, 3)
    np.testing.assert_allclose(f.other_markers[0], [0.12721622, 1.50502753, -0.88582838])
    (rb,) = f.rigid_bodies
    assert rb.id == 2 and rb.valid
    np.testing.assert_allclose(rb.position, [0.17444664, 1.4471314, -0.73430401], rtol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(rb.orientation), 1.0, atol=1e-6)
    assert list(f.model_ids) == [2, 2, 2, 2, 2, 0]
    assert list(f.marker_ids) == [1, 2, 3, 4, 5, 50007]
    assert f.labeled["params"][-1] & LABELED_UNLABELED  # the loose marker
    assert f.unlabeled_markers().shape == (1, 3)
    t = f.timing
    assert t.timestamp == pytest.approx(162734 / 120)  # Motive's time stamp is frame / rate
    assert (t.mid_exposure, t.data_received, t.transmit) == (1416497730518, 1416497745808,
                                                             1416497748722)
    assert t.precision_s is None and t.params == 0 and t.timecode_text() == "00:00:00:00.0"
    assert t.system_latency(3312787) == pytest.approx(18204 / 3312787)
    assert np.isnan(t.system_latency(None))


def test_occluded_frame():
    f = decode_message(packet("mocapframe_packet_occluded_v3.bin"), NATNET_3)
    assert f.frame_number == 269007
    assert [(s.name, len(s.positions)) for s in f.marker_sets] == [("FakeTree", 5), ("all", 5)]
    assert len(f.other_markers) == 0
    assert [rb.id for rb in f.rigid_bodies] == [7]
    assert list(f.model_ids) == [7, 7, 7, 7]
    occluded = (f.labeled["params"] & LABELED_OCCLUDED) != 0
    assert list(occluded) == [True, False, False, False]
    assert np.all(f.labeled["params"] & LABELED_HAS_MODEL)
    assert f.labeled_markers().shape == (3, 3)  # the occluded one is left out
    assert f.unlabeled_markers().shape == (0, 3)
    # the marker set holds the rigid body's markers, as the labeled list does
    np.testing.assert_allclose(f.marker_sets[0].positions[1:], f.labeled["pos"], rtol=1e-6)


def test_server_info():
    info = decode_message(packet("serverinfo_packet_v3.bin"), None)
    assert info == ServerInfo("Motive", Version(2, 1, 0, 0), Version(3, 0, 0, 0), 3312787, 1511,
                              True, "239.255.42.99")


def test_model_definitions():
    m = decode_message(packet("modeldef_packet_v3.bin"), NATNET_3)
    assert isinstance(m, ModelDefinitions) and m.complete
    assert [(s.name, s.marker_names) for s in m.marker_sets] == [
        ("RaceQuad", ("Marker1", "Marker2", "Marker3", "Marker4", "Marker5")),
        ("all", tuple(f"RaceQuad_{i}" for i in range(1, 6)))]
    (rb,) = m.rigid_bodies
    assert (rb.name, rb.id, rb.parent_id) == ("RaceQuad", 2, -1)
    assert rb.marker_offsets.shape == (5, 3) and rb.orientation is None
    assert rb.marker_names == ()  # names come with NatNet 4.0
    np.testing.assert_allclose(rb.marker_offsets[0], [0.16, 0.04, -0.03], atol=0.005)


@pytest.mark.parametrize("name, mid", [("connect_packet_v3.bin", MessageId.CONNECT),
                                       ("discovery_packet_v3.bin", MessageId.DISCOVERY)])
def test_connect_and_discovery(name, mid):
    s = decode_message(packet(name), None)
    assert s == Sender(mid, "NatNetLib", Version(3, 0, 0, 0), Version(3, 0, 0, 0))


def test_echo_and_requests():
    request = decode_message(packet("echorequest_packet_v3.bin"), None)
    response = decode_message(packet("echoresponse_packet_v3.bin"), None)
    assert request == Echo(278554190)
    assert response == Echo(278554190, 1416498545924)  # the client's stamp comes back
    assert decode_message(packet("requestmodeldef_packet_v3.bin"), None) == Text(
        MessageId.REQUEST_MODELDEF)


def test_command_traffic_of_the_capture(traffic):
    """The session's requests and responses: FrameRate answers 120.0 as a float32."""
    msgs = [decode_message(d.payload, NATNET_3) for d in traffic if d.payload[:2] != b"\x07\x00"]
    requests = [m.text for m in msgs if isinstance(m, Text) and m.id == MessageId.REQUEST]
    assert "FrameRate" in requests and "TestRequest" in requests
    responses = [m for m in msgs if isinstance(m, Response)]
    assert any(r.as_float == 120.0 for r in responses)
    assert sum(isinstance(m, Echo) for m in msgs) == 18
    assert any(isinstance(m, Text) and m.id == MessageId.UNRECOGNIZED_REQUEST for m in msgs)


def test_real_frames_reencode_byte_for_byte(frame_packets):
    for raw in frame_packets:
        assert encode_frame(decode_message(raw, NATNET_3), NATNET_3) == raw


def test_header_errors():
    raw = packet("mocapframe_packet_v3.bin")
    for data, kind in [(raw[:3], "truncated"), (raw[:-1], "truncated"), (raw + b"\0", "malformed"),
                       (b"\x63\x00\x00\x00", "foreign")]:
        with pytest.raises(PacketError) as info:
            split_message(data)
        assert info.value.kind == kind
    with pytest.raises(PacketError, match="before the NatNet version") as info:
        decode_message(raw, None)
    assert info.value.kind == "no_version"


def test_a_frame_read_as_another_version_fails_cleanly():
    """The real 3.0 frame read with 4.1's section byte counts or 2.x's layout: a PacketError
    (never garbage, never another exception)."""
    raw = packet("mocapframe_packet_v3.bin")[4:]
    for version in [Version(4, 1), Version(2, 5), Version(2, 0)]:
        with pytest.raises(PacketError):
            decode_frame(raw, version)


def test_version_parse():
    assert Version.parse("4.1") == Version(4, 1, 0, 0) and str(Version(3)) == "3.0.0.0"
    assert Version(3, 0, 0, 0) >= (3, 0) and Version(4, 0) < (4, 1)
    for bad in ["", "four", "1.2.3.4.5", "3.256"]:
        with pytest.raises(NatNetError, match="NatNet version"):
            Version.parse(bad)


def _description(kind: int, body: bytes, sized: bool) -> bytes:
    return struct.pack("<i", kind) + (struct.pack("<i", len(body)) if sized else b"") + body


def test_model_definitions_with_unknown_descriptions():
    """A camera is read past; an unknown type ends a 3.0 MODELDEF (complete False, what came
    before is kept) but is skipped by its byte count in 4.1; a negative byte count is
    malformed."""
    camera = b"cam0\0" + bytes(28)
    marker_set = b"ball\0" + struct.pack("<i", 1) + b"m\0"
    for version, sized in [(NATNET_3, False), (Version(4, 1), True)]:
        items = [_description(5, camera, sized), _description(9, b"\1\2\3", sized),
                 _description(0, marker_set, sized)]
        raw = pack_message(MessageId.MODELDEF, struct.pack("<i", 3) + b"".join(items))
        m = decode_message(raw, version)
        assert m.others[0] == (5, "cam0")
        assert m.complete == sized
        assert [s.name for s in m.marker_sets] == (["ball"] if sized else [])
    bad = pack_message(MessageId.MODELDEF, struct.pack("<iii", 1, 0, -8) + marker_set)
    with pytest.raises(PacketError, match="negative length"):
        decode_message(bad, Version(4, 1))
