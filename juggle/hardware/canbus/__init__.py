"""A CAN bus between processes over shared memory: a python-can interface plugin.

The owner of a run creates the bus (:func:`create_bus`, unlinked by :meth:`BusOwner.close`);
each process opens one node of it with python-can, as a host and the WAM's pucks share the
lab's CAN bus::

    owner = create_bus("juggle-sil", nodes=4)
    bus = can.Bus(interface="juggle_shm", channel="juggle-sil", node=0)

- :mod:`~juggle.hardware.canbus.frame`: the 40-byte frame record, encode and decode.
- :mod:`~juggle.hardware.canbus.segments`: the segments of a bus (a control table and one
  ring per node), node claims, the owner's handle.
- :mod:`~juggle.hardware.canbus.rings`: the ring ends specialised for frames (the ring's
  protocol, a cheaper path per frame).
- :mod:`~juggle.hardware.canbus.shmbus`: :class:`ShmBus`, the ``can.BusABC`` subclass
  registered as the ``juggle_shm`` interface.

x86-64 only without a warning, as :mod:`juggle.ipc` (its rings' memory ordering).
"""

from juggle.hardware.canbus.frame import FRAME, FrameError
from juggle.hardware.canbus.segments import BusOwner, BusSpec, create_bus, unlink_stale
from juggle.hardware.canbus.shmbus import INTERFACE, ShmBus

__all__ = ["FRAME", "INTERFACE", "BusOwner", "BusSpec", "FrameError", "ShmBus", "create_bus",
           "unlink_stale"]
