"""Finding the pucks: enumeration, wake-up, and each puck's property table by firmware.

libbarrett's sequence (``ProductManager::enumerate``, ``Puck::wake``, ``Puck::updateStatus``):

1. GET STAT to every node id 1..31; who answers exists (pucks answer STAT also in reset).
   libbarrett asks one id at a time with a 1 ms wait; this sends the 31 requests at once and
   listens for ``window`` seconds.
2. GET VERS and ROLE of each: ROLE gives the type (motor, safety), STAT 0 means "monitor"
   (in reset: only the common properties 0..7 answer).
3. Wake the pucks in reset: SET STAT 2 one puck at a time, 10 ms apart (a transceiver coming
   online can send the host bus-off), wait 1 s, GET STAT (must be 2), GET VERS again (the
   main firmware's version, not the monitor's).
4. Look up each puck's property table by type and VERS (:func:`.properties.property_map`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from juggle.hardware.wam import ids
from juggle.hardware.wam import protocol as pr
from juggle.hardware.wam.errors import PuckNotFoundError, ReplyTimeoutError, WakeError, WamError
from juggle.hardware.wam.link import PuckLink
from juggle.hardware.wam.properties import (
    COMMON,
    Prop,
    PropertyMap,
    PuckType,
    Stat,
    property_map,
    puck_type,
)

WAKE_REPLY_TIMEOUT = 0.05  # [s] libbarrett Puck::wake: waking pucks can take longer to answer


@dataclass(frozen=True)
class PuckInfo:
    """What enumeration learnt of one node: STAT, firmware VERS and ROLE."""

    node: int
    stat: int
    vers: int
    role: int

    @property
    def puck_type(self) -> PuckType:
        return puck_type(self.role, self.stat)


class PuckSetup:
    """Property numbers per node, and the setup steps that learn them."""

    def __init__(self, link: PuckLink, reply_timeout: float) -> None:
        self.link = link
        self.reply_timeout = reply_timeout
        self.found: dict[int, PuckInfo] = {}
        self.maps: dict[int, PropertyMap] = {}

    # --- property numbers and exchanges -------------------------------------------------------
    def number(self, node: int, prop: Prop, default: int | None = None) -> int:
        """The number of ``prop`` on ``node`` (the common ones work before :meth:`connect`)."""
        table = self.maps.get(node, COMMON)
        if default is not None and prop not in table.numbers:
            return default
        if node not in self.maps and prop not in COMMON.numbers:
            raise WamError(f"puck {node}'s property table is unknown: connect() first")
        return table.number(prop, node)

    def get(self, node: int, prop: Prop, timeout: float | None = None) -> int:
        t = self.reply_timeout if timeout is None else timeout
        return self.link.get(node, self.number(node, prop), f"{prop} of puck {node}", t)

    def get_many(self, to: int, nodes: tuple[int, ...], prop: Prop,
                 timeout: float | None = None) -> dict[int, int]:
        t = self.reply_timeout if timeout is None else timeout
        return self.link.get_many(to, nodes, self.number(nodes[0], prop), str(prop), t)

    def set(self, to: int, ref_node: int, prop: Prop, value: int) -> None:
        """SET ``prop`` of node or group ``to``, numbered as on ``ref_node``."""
        self.link.set(to, self.number(ref_node, prop), int(value))

    # --- setup --------------------------------------------------------------------------------
    def enumerate(self, window: float) -> dict[int, PuckInfo]:
        """Which nodes answer GET STAT within ``window`` [s]; their STAT, VERS and ROLE."""
        self.link.drain()
        stat = COMMON.number(Prop.STAT)
        for node in range(ids.MIN_ID, ids.MAX_ID + 1):
            self.link.send(pr.encode_get(node, stat))
        stats: dict[int, int] = {}
        deadline = time.monotonic() + window
        while (remaining := deadline - time.monotonic()) > 0:
            frame = self.link.recv(remaining)
            if frame is None:
                continue
            if frame.to == ids.PROPERTY_REPLY and frame.sender != ids.HOST:
                reply = pr.decode_property_reply(frame)
                if reply.prop == stat:
                    stats[reply.node] = reply.value
                    continue
            self.link.on_other(frame)
        self.maps.clear()
        self.found = {n: self._info(n, stats[n]) for n in sorted(stats)}
        return dict(self.found)

    def _info(self, node: int, stat: int) -> PuckInfo:
        vers = self.link.get(node, COMMON.number(Prop.VERS), f"VERS of puck {node}",
                             self.reply_timeout)
        role = self.link.get(node, COMMON.number(Prop.ROLE), f"ROLE of puck {node}",
                             self.reply_timeout)
        return PuckInfo(node, stat, vers, role)

    def wake(self, nodes: list[int], wait: float, spacing: float) -> None:
        """Wake pucks in reset: SET STAT 2 each ``spacing`` [s] apart, wait ``wait`` [s],
        check STAT and read VERS and ROLE again. :class:`WakeError` names the puck."""
        for node in nodes:
            self.link.set(node, COMMON.number(Prop.STAT), Stat.READY)
            time.sleep(spacing)
        time.sleep(wait)
        for node in nodes:
            try:
                stat = self.link.get(node, COMMON.number(Prop.STAT), f"STAT of puck {node}",
                                     max(self.reply_timeout, WAKE_REPLY_TIMEOUT))
            except ReplyTimeoutError as exc:
                raise WakeError(f"puck {node} did not wake: no answer after waiting "
                                f"{wait:.2f} s") from exc
            if stat != Stat.READY:
                raise WakeError(f"puck {node} did not wake: STAT={stat}")
            self.found[node] = self._info(node, stat)

    def connect(self, window: float, wake_wait: float, wake_spacing: float
                ) -> dict[int, PuckInfo]:
        """Enumerate, require pucks 1-4 and the safety module, wake them, load their tables."""
        found = self.enumerate(window)
        needed = (*ids.WAM_PUCKS, ids.SAFETY_MODULE)
        missing = [n for n in needed if n not in found]
        if missing:
            raise PuckNotFoundError(f"node(s) {missing} did not answer the enumeration within "
                                    f"{1e3 * window:.0f} ms (found: {sorted(found) or 'none'})")
        asleep = [n for n in needed if found[n].stat == Stat.RESET]
        if asleep:
            self.wake(asleep, wake_wait, wake_spacing)
        for node in needed:
            info = self.found[node]
            want = PuckType.SAFETY if node == ids.SAFETY_MODULE else PuckType.MOTOR
            if info.puck_type != want:
                raise WamError(f"node {node} is a {info.puck_type} puck (ROLE {info.role:#x}, "
                               f"STAT {info.stat}), expected {want}")
            self.maps[node] = property_map(info.puck_type, info.vers, node)
        return dict(self.found)


__all__ = ["PuckInfo", "PuckSetup"]
