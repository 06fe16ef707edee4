"""The live stream of a run to Foxglove viewers: the ``foxglove`` process's step.

:class:`LiveStream` serves the topics of :mod:`juggle.foxglove.topics` through the Foxglove
SDK's WebSocket server (``foxglove.host``:``foxglove.port``, loopback by default). Records go
in as the process reads them from the channels (the logger's way: it never writes to a
channel, so nothing on the control path waits for it); control ticks are thinned to
``foxglove.control_hz``. The arm's geometry and the setting are sent again every
:data:`STATIC_EVERY` seconds, for viewers that connect later. A viewer slower than the stream
loses its oldest queued messages beyond ``foxglove.backlog`` (the SDK's policy); the stream
counts what it thinned, what it could not read in time (ring overruns, the process's
``dropped``) and the viewers whose queue overflowed (:attr:`LiveStream.slow_viewers`: the SDK
reports an overflowing viewer once, in its log, not the messages it dropped).
"""

from __future__ import annotations

import logging

import numpy as np

from juggle.config.schema import Config
from juggle.errors import JuggleError
from juggle.foxglove.channels import TopicChannels
from juggle.foxglove.topics import Converter

STATIC_EVERY = 2.0  # [s]
SDK_LOGGER = "foxglove"  # the SDK's Python loggers (foxglove.websocket...)
THINNED = ("control", "joints")  # the channels at the control rate


class StreamError(JuggleError):
    """The live stream cannot start (the port is taken, the address is not this machine's)."""


class _Overflows(logging.Handler):
    """Counts the SDK's log records of a viewer's full queue ("outbox for client ... full")."""

    def __init__(self) -> None:
        super().__init__(logging.INFO)
        self.count = 0

    def emit(self, record: logging.LogRecord) -> None:
        msg = record.getMessage()
        if "outbox" in msg and "full" in msg:
            self.count += 1


class LiveStream:
    """A WebSocket server with every topic advertised; :meth:`publish` records into it."""

    def __init__(self, cfg: Config) -> None:
        import foxglove

        self._overflows = _Overflows()
        sdk_log = logging.getLogger(SDK_LOGGER)
        sdk_log.addHandler(self._overflows)
        if sdk_log.getEffectiveLevel() > logging.INFO:
            sdk_log.setLevel(logging.INFO)
        fx = cfg.foxglove
        self.context = foxglove.Context()
        try:
            self.server = foxglove.start_server(name="juggle", host=fx.host, port=fx.port,
                                                context=self.context,
                                                message_backlog_size=fx.backlog)
        except Exception as exc:  # the SDK raises its own error types
            raise StreamError(f"foxglove.host {fx.host}, foxglove.port {fx.port}: cannot "
                              f"serve there: {exc}") from None
        self.topics = TopicChannels(self.context)
        self.topics.open_all()
        self.converter = Converter(cfg)
        self.every = max(1, round(cfg.control.rate_hz / fx.control_hz))
        self.thinned = 0
        self._ticks = dict.fromkeys(THINNED, 0)
        self._static_at = -np.inf

    @property
    def port(self) -> int:
        return int(self.server.port)

    @property
    def slow_viewers(self) -> int:
        """Times a viewer's queue overflowed (the SDK then drops its oldest messages)."""
        return self._overflows.count

    @property
    def messages(self) -> int:
        return sum(self.topics.counts.values())

    def static(self, t: float) -> None:
        """Send the arm and the setting if :data:`STATIC_EVERY` has passed since the last."""
        if t - self._static_at >= STATIC_EVERY:
            self._static_at = t
            for m in self.converter.static(t):
                self.topics.log(m)

    def publish(self, channel: str, records: np.ndarray) -> None:
        """Records of ``channel`` (in their order) as messages; control-rate channels
        thinned to every ``every``-th record."""
        if channel in THINNED:
            n0 = self._ticks[channel]
            keep = (np.arange(n0, n0 + len(records)) % self.every) == 0
            self._ticks[channel] = n0 + len(records)
            self.thinned += int(len(records) - keep.sum())
            records = records[keep]
        for m in self.converter.convert(channel, records):
            self.topics.log(m)

    def close(self) -> None:
        self.topics.close()
        self.server.stop()
        logging.getLogger(SDK_LOGGER).removeHandler(self._overflows)
