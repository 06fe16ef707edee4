"""OptiTrack NatNet: decode Motive's UDP stream, and stream like Motive for the simulation.

- :mod:`~juggle.hardware.natnet.protocol`: message ids, :class:`Version`, ports;
  :mod:`~juggle.hardware.natnet.errors`: :class:`NatNetError` and its family.
- :mod:`~juggle.hardware.natnet.decode` / :mod:`~juggle.hardware.natnet.frame`: FRAMEOFDATA
  of NatNet 2.x to 4.x into a :class:`MocapFrame`; :mod:`~juggle.hardware.natnet.messages`:
  the other messages; :mod:`~juggle.hardware.natnet.modeldef`: model definitions.
- :mod:`~juggle.hardware.natnet.encode`: the inverse (frames, server info, requests).
- :class:`Receiver`: datagrams to :class:`MarkerFrame` values (markers (M, 3) [m] in Motive's
  frame, latency, exposure time), counting and skipping what it cannot use; never raises.
- :class:`NatNetClient`: the UDP client (unicast or multicast) around a receiver.
- :class:`NatNetEmitter`: a minimal simulated Motive sending frames unicast.
- :mod:`~juggle.hardware.natnet.pcap`: UDP datagrams out of pcapng/pcap captures (replay).

Positions stay in Motive's frame here; the mocap process converts them with the
capture-to-world transform of :func:`juggle.io.takes.world_transform`
(:meth:`MarkerFrame.in_world`).
"""

from juggle.hardware.natnet.client import ClientConfig, NatNetClient
from juggle.hardware.natnet.decode import decode_frame
from juggle.hardware.natnet.emitter import NatNetEmitter
from juggle.hardware.natnet.encode import encode_frame, marker_frame
from juggle.hardware.natnet.errors import ConnectTimeoutError, NatNetError, PacketError
from juggle.hardware.natnet.frame import MocapFrame
from juggle.hardware.natnet.messages import ServerInfo, decode_message
from juggle.hardware.natnet.protocol import MessageId, Version
from juggle.hardware.natnet.receiver import MarkerFrame, MarkerSource, Receiver, ReceiverCounts

__all__ = ["ClientConfig", "ConnectTimeoutError", "MarkerFrame", "MarkerSource", "MessageId",
           "MocapFrame", "NatNetClient", "NatNetEmitter", "NatNetError", "PacketError",
           "Receiver", "ReceiverCounts", "ServerInfo", "Version", "decode_frame",
           "decode_message", "encode_frame", "marker_frame"]
