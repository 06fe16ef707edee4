"""Record layouts: seq and t first, reserved names, descriptions that survive JSON."""

import json

import numpy as np
import pytest

from juggle.ipc import ChannelError, record_dtype
from juggle.ipc.layout import describe, from_description


def _round_trip(dtype):
    return from_description(json.loads(json.dumps(describe(dtype))))


def test_record_dtype_puts_seq_and_t_first_aligned():
    dt = record_dtype([("q", np.float64, (4,)), ("flag", np.uint8), ("n", np.int64)])
    assert dt.names[:2] == ("seq", "t") and dt.names[2:] == ("q", "flag", "n")
    assert dt.fields["seq"] == (np.dtype(np.uint64), 0)
    assert dt.fields["t"] == (np.dtype(np.float64), 8)
    assert dt.isalignedstruct
    assert dt.fields["n"][1] % 8 == 0  # after the uint8: padded to its 8-byte boundary
    assert dt.itemsize % 8 == 0


def test_record_dtype_of_no_fields_is_the_header_only():
    dt = record_dtype([])
    assert dt.names == ("seq", "t") and dt.itemsize == 16


@pytest.mark.parametrize("name", ["seq", "t"])
def test_reserved_names_are_rejected(name):
    with pytest.raises(ChannelError, match=name):
        record_dtype([("x", np.float64), (name, np.float64)])


@pytest.mark.parametrize("fields", [
    [("q", np.float64, (4,)), ("qd", np.float64, (4,))],  # sub-arrays
    [("a", np.uint8), ("b", np.float64), ("c", np.int16)],  # padding inside and at the end
    [("a", np.uint8), ("sub", [("p", np.float32, (2, 2)), ("q", np.int8)]),
     ("m", np.float64, (3,))],  # nested, itself padded
    [("img", np.uint8, (2, 3, 4)), ("ok", np.bool_)],  # multi-dimensional sub-array
], ids=["subarray", "padded", "nested", "ndim"])
def test_description_round_trips_through_json(fields):
    dt = record_dtype(fields)
    back = _round_trip(dt)
    assert back == dt
    assert back.itemsize == dt.itemsize
    assert back.names == dt.names
    assert all(back.fields[n][1] == dt.fields[n][1] for n in dt.names)  # same offsets
    # the same bytes read the same through either dtype
    rng = np.random.default_rng(3)
    raw = rng.integers(0, 256, size=3 * dt.itemsize, dtype=np.uint8)
    a, b = raw.view(dt), raw.view(back)
    for name in dt.names:
        np.testing.assert_array_equal(a[name], b[name])


def test_description_of_a_plain_dtype_round_trips():
    assert _round_trip(np.dtype("<f8")) == np.dtype("<f8")
    assert _round_trip(np.dtype(np.uint64)) == np.dtype(np.uint64)
