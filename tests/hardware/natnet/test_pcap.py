"""The capture reader: the real pcapng session, and small captures built here (classic pcap,
Ethernet with a VLAN tag, IPv4 fragments, other protocols)."""

import struct

import pytest

from juggle.hardware.natnet.pcap import LINK_ETHERNET, PcapError, read_udp

from .conftest import fixture_path


def test_the_session_capture(traffic):
    assert len(traffic) == 550
    frames = [d for d in traffic if d.payload[:2] == b"\x07\x00"]
    assert len(frames) == 518
    assert {(d.src, d.dst) for d in frames} == {(("192.168.0.106", 1511),
                                                 ("239.255.42.99", 1511))}
    times = [d.t for d in traffic]
    assert times == sorted(times)
    assert 6.0 < times[-1] - times[0] < 8.0  # a 7 s session (Wireshark's microseconds)
    first = traffic[0]
    assert first.dst == ("192.168.0.255", 1510) and first.payload[:2] == b"\x0e\x00"  # discovery


def _ipv4(src, dst, proto, body, ident=1, offset=0, more=False):
    flags = (0x2000 if more else 0) | (offset // 8)
    header = struct.pack(">BBHHHBBH4s4s", 0x45, 0, 20 + len(body), ident, flags, 64, proto, 0,
                         bytes(src), bytes(dst))
    return header + body


def _udp(sport, dport, payload):
    return struct.pack(">HHHH", sport, dport, 8 + len(payload), 0) + payload


def _ether(ip, vlan=False):
    tag = struct.pack(">HH", 0x8100, 5) if vlan else b""
    return bytes(12) + tag + b"\x08\x00" + ip


def _classic_pcap(frames):
    out = struct.pack("<IHHiIII", 0xA1B2C3D4, 2, 4, 0, 0, 65535, LINK_ETHERNET)
    for k, f in enumerate(frames):
        out += struct.pack("<IIII", 100 + k, 250_000, len(f), len(f)) + f
    return out


def test_a_built_capture(tmp_path):
    a, b = [10, 0, 0, 1], [10, 0, 0, 2]
    whole = _udp(1511, 5000, bytes(range(200)) * 20)  # 4008 bytes: sent in three fragments
    parts = [whole[0:1480], whole[1480:2960], whole[2960:]]
    frames = [
        _ether(_ipv4(a, b, 17, _udp(1510, 4000, b"plain"))),
        _ether(_ipv4(a, b, 6, b"\0" * 20)),  # TCP: skipped
        bytes(12) + b"\x86\xdd" + bytes(40),  # IPv6: skipped
        _ether(_ipv4(a, b, 17, parts[1], ident=7, offset=1480, more=True), vlan=True),
        _ether(_ipv4(a, b, 17, parts[0], ident=7, offset=0, more=True)),
        _ether(_ipv4(a, b, 17, parts[2], ident=7, offset=2960)),
    ]
    path = tmp_path / "built.pcap"
    path.write_bytes(_classic_pcap(frames))
    got = list(read_udp(path))
    assert [d.payload for d in got] == [b"plain", bytes(range(200)) * 20]
    assert got[0].src == ("10.0.0.1", 1510) and got[0].dst == ("10.0.0.2", 4000)
    assert got[0].t == pytest.approx(100.25)


def test_not_a_capture(tmp_path):
    bad = tmp_path / "x.pcapng"
    bad.write_bytes(b"definitely not a capture file")
    with pytest.raises(PcapError, match="not a pcapng or pcap"):
        list(read_udp(bad))
    with pytest.raises(PcapError, match="cannot read"):
        list(read_udp(tmp_path / "missing.pcapng"))


def test_a_cut_pcapng(tmp_path):
    """The packets before the cut are read, then the cut is an error naming the offset."""
    data = fixture_path("raw/traffic.pcapng").read_bytes()
    cut = tmp_path / "cut.pcapng"
    cut.write_bytes(data[:len(data) // 2])
    got = []
    with pytest.raises(PcapError, match="cut or malformed"):
        got.extend(read_udp(cut))
    assert 200 < len(got) < 350
