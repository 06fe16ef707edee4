"""The puck link's reply collection on python-can's virtual bus."""

from __future__ import annotations

import can
import pytest

from juggle.hardware.wam import ReplyTimeoutError, ids
from juggle.hardware.wam import protocol as pr
from juggle.hardware.wam.link import PuckLink


@pytest.fixture
def pair(channel):
    host = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    wam = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    yield PuckLink(host), wam
    host.shutdown()
    wam.shutdown()


def _reply(node: int, counts: int) -> can.Message:
    return pr.encode_position_reply(node, counts).to_message()


def test_replies_that_came_in_time_are_taken_after_the_deadline(pair):
    """A caller descheduled past its deadline finds the replies pending: no timeout."""
    link, wam = pair
    for n in ids.WAM_PUCKS:
        wam.send(_reply(n, 100 * n))
    got = link.collect(ids.MOTOR_POSITION, ids.WAM_PUCKS, lambda f: True, 0.0, "positions")
    assert sorted(got) == list(ids.WAM_PUCKS)
    assert [pr.decode_position_reply(got[n]).counts for n in ids.WAM_PUCKS] == [100, 200,
                                                                               300, 400]


def test_a_missing_reply_times_out_naming_the_puck(pair):
    link, wam = pair
    for n in ids.WAM_PUCKS[:3]:
        wam.send(_reply(n, 1))
    with pytest.raises(ReplyTimeoutError) as err:
        link.collect(ids.MOTOR_POSITION, ids.WAM_PUCKS, lambda f: True, 0.01, "positions")
    assert err.value.nodes == (ids.WAM_PUCKS[3],)
