"""The Foxglove SDK channels of the topics, bound to one SDK context (an MCAP file, a server).

Foxglove's own types go on the SDK's typed channels (protobuf); our JSON topics carry a JSON
schema named after the topic's schema in :data:`~juggle.foxglove.topics.TOPICS` (the plot
panel offers their fields). Channels are made when their topic first has a message.
"""

from __future__ import annotations

import json
from collections import Counter
from typing import Any

from juggle.foxglove.topics import TOPICS, Message

_NUMS = {"type": "array", "items": {"type": ["number", "null"]}}
_NUM = {"type": ["number", "null"]}
# JSON schemas of our topics (properties only; every message has these keys, some may be null)
JSON_SCHEMAS: dict[str, dict[str, Any]] = {
    "juggle.Control": {"t_tick": _NUM, "q": _NUMS, "qd": _NUMS, "tau": _NUMS,
                       "period_err_us": _NUM, "mode": {"type": "string"},
                       "stage": {"type": "string"}, "plan": {"type": "integer"}},
    "juggle.Applied": {"t_state": _NUM, "q": _NUMS, "qd": _NUMS, "tau_applied": _NUMS},
    "juggle.TrackingError": {"q_error": _NUMS, "qd_error": _NUMS, "q_ref": _NUMS,
                             "qd_ref": _NUMS},
    "juggle.Tracks": {"t_frame": _NUM, "accepted": {"type": "boolean"},
                      "n": {"type": "integer"}, "selected": {"type": ["integer", "null"]},
                      "balls": {"type": "array", "items": {"type": "object", "properties": {
                          "id": {"type": "integer"}, "phase": {"type": ["string", "null"]},
                          "pos": _NUMS, "vel": _NUMS, "pos_std": _NUM}}},
                      "touchdown": {"type": ["object", "null"], "properties": {
                          "t": _NUM, "pos": _NUMS, "std_xy": _NUMS}}},
    "juggle.TrackErrors": {"ids": {"type": "array", "items": {"type": "integer"}},
                           "error": _NUMS, "max": _NUM, "mean": _NUM},
    "juggle.Solve": {"t_call": _NUM, "ball": {"type": "integer"},
                     "decision": {"type": "string"}, "phase": {"type": "string"},
                     "reason": {"type": "string"}, "solve_ms": _NUM,
                     "iterations": {"type": "integer"}, "latency_ms": _NUM,
                     "plan": {"type": "integer"}, "slack": _NUM, "moved": {"type": "boolean"},
                     "funnel_slack": _NUM},
    "juggle.Plan": {"plan": {"type": "integer"}, "ball": {"type": "integer"}, "t_start": _NUM,
                    "t_catch": _NUM, "t_release": _NUM, "t_end": _NUM, "solve_ms": _NUM,
                    "release_speed": _NUM},
}


def json_schema(name: str) -> Any:  # -> foxglove.Schema
    """The SDK schema of our JSON type ``name``."""
    import foxglove

    body = {"title": name, "type": "object", "properties": JSON_SCHEMAS[name]}
    return foxglove.Schema(name=name, encoding="jsonschema", data=json.dumps(body).encode())


def _typed(name: str) -> Any:
    """The SDK's channel class of Foxglove type ``name`` (``foxglove.SceneUpdate``)."""
    import foxglove.channels as fc

    return getattr(fc, name.split(".", 1)[1] + "Channel")


class TopicChannels:
    """Logs :class:`~juggle.foxglove.topics.Message` values to their topic's channel in the
    SDK ``context``; ``counts``: messages logged per topic."""

    def __init__(self, context: Any) -> None:
        self.context = context
        self._channels: dict[str, Any] = {}
        self.counts: Counter[str] = Counter()

    def channel(self, topic: str) -> Any:
        ch = self._channels.get(topic)
        if ch is None:
            schema = TOPICS[topic][0]
            if schema.startswith("foxglove."):
                ch = _typed(schema)(topic, context=self.context)
            else:
                import foxglove

                ch = foxglove.Channel(topic, schema=json_schema(schema), message_encoding="json",
                                      context=self.context)
            self._channels[topic] = ch
        return ch

    def open_all(self) -> None:
        """Make every topic's channel now (a live server advertises them from the start)."""
        for topic in TOPICS:
            self.channel(topic)

    def log(self, m: Message) -> None:
        ch = self.channel(m.topic)
        ns = max(0, round(m.t * 1e9))
        if isinstance(m.message, dict):
            ch.log(json.dumps(m.message).encode(), log_time=ns)
        else:
            ch.log(m.message, log_time=ns)
        self.counts[m.topic] += 1

    def close(self) -> None:
        for ch in self._channels.values():
            ch.close()
        self._channels.clear()
