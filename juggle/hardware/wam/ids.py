"""Node ids, groups and the 11-bit arbitration id of the WAM's CAN bus.

Source for every number here: libbarrett ``include/barrett/products/puck.h`` and
``puck_group.h`` (as collected in ``shared/reference/wam-can.md``). An arbitration id packs the
sender (5 bits, ``from``) and the addressee (``to``: a node id, or a group when bit 0x400 is
set)::

    can_id = (to & 0x41F) | ((from & 0x1F) << 5)

so a frame from the host (node 0) to puck 3 has id 3, and puck 3's property reply to the
property-reply group 6 has id ``(3 << 5) | 0x406``.
"""

from __future__ import annotations

HOST = 0  # the control PC's node id (libbarrett Puck::HOST_ID)
WAM_PUCKS = (1, 2, 3, 4)  # the 4-DoF WAM's motor pucks, joint order (libbarrett FIRST_WAM_ID 1)
SAFETY_MODULE = 10  # libbarrett ProductManager SAFETY_MODULE_ID
MIN_ID, MAX_ID = 1, 31  # node ids that enumeration asks (libbarrett Puck::MIN_ID/MAX_ID)

GROUP_BIT = 0x400  # libbarrett Puck::GROUP_MASK
TO_MASK = 0x41F  # libbarrett Puck::TO_MASK
FROM_MASK = 0x3E0  # libbarrett Puck::FROM_MASK
NODE_MASK = 0x1F  # libbarrett Puck::NODE_ID_MASK
NODE_SHIFT = 5  # libbarrett Puck::NODE_ID_WIDTH

# Broadcast groups (libbarrett PuckGroup::BroadcastGroup).
WHOLE_BUS = GROUP_BIT | 0  # every puck but the safety module
LOWER_WAM = GROUP_BIT | 1  # packed torques for pucks 1-4
UPPER_WAM = GROUP_BIT | 2  # packed torques for pucks 5-7 (not on a 4-DoF WAM)
WAM = GROUP_BIT | 4  # all WAM pucks: the position requests go here
# Feedback groups: where pucks send their replies (libbarrett PuckGroup::FeedbackGroup).
MOTOR_POSITION = GROUP_BIT | 3
PROPERTY_REPLY = GROUP_BIT | 6
SECONDARY_POSITION = GROUP_BIT | 7  # joint encoders (none on our 4-DoF WAM)
# The safety module's periodic broadcast from node 10 to group 0 (libbarrett bus_manager.cpp
# drops bus id 1344 = 0x540): not a reply; the driver ignores it.
SAFETY_BROADCAST_ID = (SAFETY_MODULE << NODE_SHIFT) | WHOLE_BUS


def bus_id(sender: int, to: int) -> int:
    """The arbitration id of a frame from node ``sender`` to a node or group ``to``."""
    if not 0 <= sender <= NODE_MASK:
        raise ValueError(f"sender node id {sender} is not in 0..31")
    if to & ~TO_MASK:
        raise ValueError(f"addressee {to:#x} is neither a node id (0..31) nor a group (0x400|g)")
    return (to & TO_MASK) | ((sender & NODE_MASK) << NODE_SHIFT)


def split_bus_id(can_id: int) -> tuple[int, int]:
    """``(sender, to)`` of an 11-bit arbitration id (``to`` keeps the group bit)."""
    return (can_id & FROM_MASK) >> NODE_SHIFT, can_id & TO_MASK


def is_group(to: int) -> bool:
    """True if the addressee ``to`` is a group (bit 0x400), not a single node."""
    return bool(to & GROUP_BIT)


__all__ = [
    "GROUP_BIT",
    "HOST",
    "LOWER_WAM",
    "MAX_ID",
    "MIN_ID",
    "MOTOR_POSITION",
    "PROPERTY_REPLY",
    "SAFETY_BROADCAST_ID",
    "SAFETY_MODULE",
    "SECONDARY_POSITION",
    "UPPER_WAM",
    "WAM",
    "WAM_PUCKS",
    "WHOLE_BUS",
    "bus_id",
    "is_group",
    "split_bus_id",
]
