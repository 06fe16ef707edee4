"""The live processes of `juggle run`: thin shells around the library's step code.

Each module has ``run(node)``, called by :func:`juggle.runtime.node.entry` in its own process
with a :class:`~juggle.runtime.node.Node` (channels, heartbeat, the supervisor's commands).
"""
