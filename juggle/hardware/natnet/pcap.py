"""UDP datagrams out of a packet capture (pcapng, or classic pcap): replay of recorded NatNet.

Pure Python, for tests and for a lab tool that replays a session captured with Wireshark or
tcpdump (``udp and portrange 1510-1511``). pcapng: blocks of ``uint32 type, uint32 length,
body, uint32 length`` in the byte order of the section header's magic; interface description
blocks give the link type and the time stamp resolution (``if_tsresol``), enhanced and simple
packet blocks carry the frames. Link layers: Ethernet (with 802.1Q tags), BSD loopback, Linux
cooked (SLL) and raw IP. IPv4 only; fragments are reassembled; UDP checksums are not checked.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from juggle.errors import JuggleError

_SHB = 0x0A0D0D0A
_IDB, _SPB, _EPB = 1, 3, 6
_BYTE_ORDER_MAGIC = 0x1A2B3C4D
_PCAP_MAGICS = {b"\xd4\xc3\xb2\xa1": ("<", 1e-6), b"\xa1\xb2\xc3\xd4": (">", 1e-6),
                b"\x4d\x3c\xb2\xa1": ("<", 1e-9), b"\xa1\xb2\x3c\x4d": (">", 1e-9)}
LINK_NULL, LINK_ETHERNET, LINK_RAW, LINK_SLL = 0, 1, 101, 113


class PcapError(JuggleError):
    """A capture file is missing, not a capture, or its blocks are cut; names the file."""


@dataclass(frozen=True)
class UdpDatagram:
    """One UDP datagram of a capture.

    Attributes:
        t: capture time [s] (POSIX time of the capturing host). src, dst: (IPv4 address,
        port). payload: the UDP payload.
    """

    t: float
    src: tuple[str, int]
    dst: tuple[str, int]
    payload: bytes


@dataclass(frozen=True)
class _Interface:
    link: int
    tick: float  # [s] per time stamp unit
    offset: float  # [s] added to every time stamp


def read_udp(path: str | Path) -> Iterator[UdpDatagram]:
    """The UDP datagrams of a pcapng or pcap file, in capture order (other frames skipped)."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise PcapError(f"{p}: cannot read: {exc}") from None
    frames = _pcap_frames(p, data) if data[:4] in _PCAP_MAGICS else _pcapng_frames(p, data)
    fragments: dict[tuple, dict[int, bytes]] = {}
    for t, link, frame in frames:
        ip = _ip_packet(link, frame)
        if ip is not None:
            dgram = _udp(t, ip, fragments)
            if dgram is not None:
                yield dgram


def _pcapng_frames(p: Path, data: bytes) -> Iterator[tuple[float, int, bytes]]:
    """(time [s], link type, link-layer frame) per packet block."""
    pos, order = 0, "<"
    interfaces: list[_Interface] = []
    while pos + 12 <= len(data):
        if data[pos:pos + 4] == struct.pack("<I", _SHB):
            magic = data[pos + 8:pos + 12]
            order = "<" if magic == struct.pack("<I", _BYTE_ORDER_MAGIC) else ">"
            if magic != struct.pack(order + "I", _BYTE_ORDER_MAGIC):
                raise PcapError(f"{p}: offset {pos}: bad section byte-order magic {magic.hex()}")
            interfaces = []
        elif pos == 0:
            raise PcapError(f"{p}: not a pcapng or pcap capture (starts {data[:4].hex()})")
        kind, length = struct.unpack_from(order + "II", data, pos)
        if length < 12 or length % 4 or pos + length > len(data):
            raise PcapError(f"{p}: offset {pos}: block of length {length} is cut or malformed")
        body = data[pos + 8:pos + length - 4]
        pos += length
        if kind == _IDB and len(body) >= 8:
            interfaces.append(_interface(order, body))
        elif kind == _EPB and len(body) >= 20:
            iface, hi, lo, caplen = struct.unpack_from(order + "IIII", body, 0)
            if iface < len(interfaces) and 20 + caplen <= len(body):
                i = interfaces[iface]
                yield (hi << 32 | lo) * i.tick + i.offset, i.link, body[20:20 + caplen]
        elif kind == _SPB and len(body) >= 4 and interfaces:
            (size,) = struct.unpack_from(order + "I", body, 0)
            yield 0.0, interfaces[0].link, body[4:4 + size]


def _interface(order: str, body: bytes) -> _Interface:
    link = struct.unpack_from(order + "H", body, 0)[0]
    tick, offset = 1e-6, 0.0
    pos = 8
    while pos + 4 <= len(body):
        code, size = struct.unpack_from(order + "HH", body, pos)
        value = body[pos + 4:pos + 4 + size]
        if code == 0:
            break
        if code == 9 and size >= 1:  # if_tsresol: 10^-v, or 2^-v with the top bit set
            v = value[0]
            tick = 2.0 ** -(v & 0x7F) if v & 0x80 else 10.0 ** -v
        elif code == 14 and size >= 8:  # if_tsoffset [s]
            offset = float(struct.unpack_from(order + "q", value, 0)[0])
        pos += 4 + (size + 3) // 4 * 4
    return _Interface(link, tick, offset)


def _pcap_frames(p: Path, data: bytes) -> Iterator[tuple[float, int, bytes]]:
    order, tick = _PCAP_MAGICS[data[:4]]
    if len(data) < 24:
        raise PcapError(f"{p}: pcap header cut at {len(data)} bytes")
    link = struct.unpack_from(order + "I", data, 20)[0] & 0xFFFF
    pos = 24
    while pos + 16 <= len(data):
        sec, frac, caplen, _ = struct.unpack_from(order + "IIII", data, pos)
        if pos + 16 + caplen > len(data):
            raise PcapError(f"{p}: offset {pos}: record of {caplen} bytes is cut")
        yield sec + frac * tick, link, data[pos + 16:pos + 16 + caplen]
        pos += 16 + caplen


def _ip_packet(link: int, frame: bytes) -> bytes | None:
    """The IPv4 packet in a link-layer frame, or None (another protocol, or cut)."""
    if link == LINK_ETHERNET:
        pos = 12
        ethertype = int.from_bytes(frame[pos:pos + 2], "big")
        while ethertype in (0x8100, 0x88A8) and len(frame) >= pos + 6:  # VLAN tags
            pos += 4
            ethertype = int.from_bytes(frame[pos:pos + 2], "big")
        return frame[pos + 2:] if ethertype == 0x0800 else None
    if link == LINK_NULL:
        return frame[4:] if frame[4:5] and frame[4] >> 4 == 4 else None
    if link == LINK_SLL:
        return frame[16:] if frame[14:16] == b"\x08\x00" else None
    if link == LINK_RAW:
        return frame if frame[:1] and frame[0] >> 4 == 4 else None
    return None


def _udp(t: float, ip: bytes, fragments: dict[tuple, dict[int, bytes]]) -> UdpDatagram | None:
    if len(ip) < 20 or ip[0] >> 4 != 4:
        return None
    ihl = (ip[0] & 0x0F) * 4
    total = int.from_bytes(ip[2:4], "big")
    if ip[9] != 17 or ihl < 20 or total < ihl or total > len(ip):
        return None
    flags_offset = int.from_bytes(ip[6:8], "big")
    more, offset = bool(flags_offset & 0x2000), (flags_offset & 0x1FFF) * 8
    body = ip[ihl:total]
    if more or offset:
        key = (ip[12:20], ip[4:6])
        parts = fragments.setdefault(key, {})
        parts[offset] = body
        if not more:
            parts[-1] = b""  # the last fragment has arrived
        whole = _reassemble(parts)
        if whole is None:
            return None
        del fragments[key]
        body = whole
    if len(body) < 8:
        return None
    sport, dport, length = struct.unpack_from(">HHH", body, 0)
    if length < 8 or length > len(body):
        return None
    src = (".".join(map(str, ip[12:16])), sport)
    dst = (".".join(map(str, ip[16:20])), dport)
    return UdpDatagram(t, src, dst, bytes(body[8:length]))


def _reassemble(parts: dict[int, bytes]) -> bytes | None:
    """The whole payload once every fragment is there, else None."""
    if -1 not in parts:
        return None
    out, pos = bytearray(), 0
    for off in sorted(k for k in parts if k >= 0):
        if off != pos:
            return None
        out += parts[off]
        pos += len(parts[off])
    return bytes(out)
