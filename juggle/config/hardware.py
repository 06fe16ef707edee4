"""The lab hardware's settings: the WAM over CAN (``can``) and OptiTrack NatNet (``natnet``).

Part of the schema (:mod:`juggle.config.schema`, which assembles every section).
"""

from __future__ import annotations

from dataclasses import dataclass

from juggle.config.fields import ConfigError, join_key, setting


@dataclass(frozen=True)
class CanConfig:
    """The WAM over CAN (``runtime.robot: can``)."""

    interface: str = setting(
        "juggle_shm", "python-can interface of the bus: juggle_shm (the shared-memory bus "
        "between the control and sim processes, software in the loop; `juggle run` creates "
        "it), or the lab's adapter (socketcan, pcan, kvaser, ...; with runtime.world lab).",
    )
    channel: str = setting(
        "juggle-sil", "python-can channel: the shared-memory bus's name, or the adapter's "
        "(can0, PCAN_USBBUS1, ...).",
    )
    bitrate: int = setting(
        1_000_000, "Bit rate [bit/s] (the WAM's bus runs at 1 Mbit/s; SocketCAN takes it from "
        "`ip link` instead).", gt=0,
    )
    node: int = setting(0, "juggle_shm: the bus node of the control process (the host).", ge=0)
    emulator_node: int = setting(
        1, "juggle_shm: the bus node of the sim process's WAM emulator.", ge=0
    )
    velocity_limit: float = setting(
        6.0, "Safety module velocity fault (VL2) set at startup [m/s] at the elbow and end "
        "point (the warning VL1 is 0.9 of it). Barrett's samples use 1.5 m/s, but juggling "
        "moves the end point at up to 4.6 m/s (p99 4.4 m/s in a 25 s live run) and a late "
        "replan at 5.1 m/s: 6 m/s leaves that margin and still faults a runaway arm.", gt=0,
    )
    torque_limit: int = setting(
        8000, "Safety module torque fault (TL2) set at startup [puck counts per motor] (the "
        "warning TL1 is 0.9 of it; the pucks saturate at 8191).", gt=0, le=8191,
    )
    activate_timeout: float = setting(
        60.0, "At startup, the control process waits this long for the operator's "
        "Shift-activate on the pendant [s] (the sim process presses it in software in the "
        "loop).", gt=0,
    )
    recv_spin: float = setting(
        0.0003, "juggle_shm: a waiting receive of the control process polls without sleeping "
        "this long, then sleeps 50 us between polls [s] (the bus's default; 0 sleeps from the "
        "start: software in the loop on 2 cores, where the reply waits for the sim process "
        "anyway).", ge=0, le=0.01,
    )
    heartbeat_timeout: float = setting(
        0.2, "The WAM emulator's safety module idles the arm (heartbeat fault) when no "
        "position request came for this long [s] of run time after the Shift-activate: the "
        "robot's own watchdog when the control process dies (the real one is in Barrett's "
        "firmware).", gt=0,
    )

    def validate(self, prefix: str) -> None:
        if self.interface == "juggle_shm" and self.node == self.emulator_node:
            raise ConfigError(f"{join_key(prefix, 'node')} and {join_key(prefix, 'emulator_node')} "
                              f"must differ, both are {self.node}")

    def bus_settings(self, node: int | None = None) -> dict:
        """python-can keyword arguments of the bus (``node``: the juggle_shm node to open)."""
        out: dict = {"interface": self.interface, "channel": self.channel,
                     "bitrate": self.bitrate}
        if self.interface == "juggle_shm":
            out["node"] = self.node if node is None else node
            out["spin"] = self.recv_spin
        return out


@dataclass(frozen=True)
class NatNetConfig:
    """OptiTrack Motive's NatNet stream (the mocap process's `natnet` source; in simulation the
    sim process serves it on 127.0.0.1)."""

    server: str = setting("127.0.0.1", "Motive's IPv4 address (the NatNet server).")
    local: str = setting(
        "127.0.0.1", "This machine's address on Motive's network (the interface the sockets "
        "bind to and the multicast group is joined on).",
    )
    command_port: int = setting(
        1510, "Motive's command port (NatNet default 1510; 0 lets the simulated cameras take "
        "any free port, for tests that connect to them directly).", ge=0, le=65535,
    )
    data_port: int = setting(
        1511, "The port frames arrive on (NatNet default 1511; 0: any free port, unicast "
        "only).", ge=0, le=65535,
    )
    multicast: bool = setting(False, "Join the multicast group (Motive's Transmission Type "
                              "multicast), else unicast.")
    group: str = setting("239.255.42.99", "NatNet's multicast group (Motive's default).")
    version: str = setting(
        "3.0", "NatNet version to decode with until the server's answer to the client's "
        "CONNECT says its own (a SERVERINFO nobody asked for is ignored; the lab's captures "
        "are 3.0).",
    )
    source: str = setting(
        "unlabeled", "Which markers are the balls: unlabeled (the labeled list's loose "
        "markers, model 0: where Motive puts them), labeled (all labeled markers), other (the "
        "legacy other-markers list).", choices=("unlabeled", "labeled", "other"),
    )
    up_axis: str = setting("y", "Motive's up axis (y: Motive's default; z).",
                           choices=("y", "z"))
    yaw_deg: float = setting(0.0, "Capture-to-world yaw about the world's up axis [deg].")
    offset: tuple[float, ...] = setting(
        (0.0, 0.0, 0.0), "Capture-to-world offset [m], after the axes and the yaw.", length=3
    )
    connect_timeout: float = setting(
        30.0, "The mocap process waits this long for Motive's SERVERINFO [s].", gt=0
    )
    max_marker_sets: int = setting(
        64, "A frame with more marker sets is dropped before the rest is decoded (counted "
        "oversized): bounds one frame's decode under a flood.", ge=1, le=100000,
    )
    max_markers: int = setting(
        2048, "The most markers of one list (a marker set, the labeled markers, the other "
        "markers) a frame may carry; more: dropped as oversized.", ge=1, le=100000,
    )
    max_rigid_bodies: int = setting(
        128, "The most rigid bodies (also per skeleton and per asset) a frame may carry; "
        "more: dropped as oversized.", ge=1, le=100000,
    )
    recv_buffer: int = setting(
        8 << 20, "The NatNet sockets' receive buffer [bytes]: room for a burst of 64 KB "
        "datagrams to queue without losing the frames behind it (beyond net.core.rmem_max "
        "only as root).", ge=65536, le=1 << 30,
    )

    def validate(self, prefix: str) -> None:
        from juggle.errors import JuggleError
        from juggle.hardware.natnet.protocol import Version

        try:
            Version.parse(self.version)
        except JuggleError as exc:
            raise ConfigError(f"{join_key(prefix, 'version')} = {self.version!r}: {exc}") from None
