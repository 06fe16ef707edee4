"""The channel table of a run and its record layouts."""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from juggle.config import load_config
from juggle.control.command import Mode
from juggle.ipc.layout import describe, from_description
from juggle.planning.grid import GridShape
from juggle.runtime import records as r

CFG = load_config()


@pytest.fixture(params=["default", "slow", "fine"])
def cfg(request):
    """The default configuration, one with slow streams and one with a fine planner grid."""
    overrides = {
        "default": [],
        "slow": ["mocap.rate_hz=5", "planner.rate_hz=1", "control.rate_hz=2"],
        "fine": ["planner.n_approach=40", "planner.n_carry=30", "planner.n_recovery=50"],
    }[request.param]
    return load_config(overrides=overrides)


def test_every_channel_name_is_unique(cfg):
    names = [s.name for s in r.channel_specs(cfg)]
    assert len(names) == len(set(names))


def test_every_process_has_a_status_slot(cfg):
    specs = {s.name: s for s in r.channel_specs(cfg)}
    for p in r.PROCESSES:
        spec = specs[f"status.{p}"]
        assert not spec.is_ring and spec.dtype == r.STATUS


def test_rings_hold_at_least_64_records(cfg):
    rings = [s for s in r.channel_specs(cfg) if s.is_ring]
    assert rings
    assert all(s.capacity >= 64 for s in rings)


def test_rings_hold_their_seconds_of_stream():
    specs = {s.name: s for s in r.channel_specs(CFG, ring_seconds=8.0)}
    assert specs["frames"].capacity == int(CFG.mocap.rate_hz * 8)
    assert specs["control"].capacity == int(CFG.control.rate_hz * 8)
    assert specs["plans"].capacity == max(64, int(CFG.planner.rate_hz * 8))
    longer = {s.name: s for s in r.channel_specs(CFG, ring_seconds=20.0)}
    assert longer["control"].capacity == int(CFG.control.rate_hz * 20)


def test_logged_channels_are_rings(cfg):
    specs = {s.name: s for s in r.channel_specs(cfg)}
    for name in r.LOGGED:
        assert specs[name].is_ring, name


def test_plan_dtype_fits_the_configured_knots(cfg):
    specs = {s.name: s for s in r.channel_specs(cfg)}
    p = cfg.planner
    shape = GridShape(p.n_approach, p.n_carry, p.n_recovery, p.n_cone)
    knots = shape.n_intervals + 1
    assert r.max_knots(cfg) == knots
    for name in ("plan", "plans"):
        dt = specs[name].dtype
        assert dt["knots"].shape == (knots,)
        assert dt["states"].shape == (knots, 12)
        assert dt["jerks"].shape == (knots - 1, 4)
    assert specs["plan"].dtype == specs["plans"].dtype


def test_slots_and_rings_share_layouts():
    specs = {s.name: s for s in r.channel_specs(CFG)}
    assert specs["balls"].dtype == specs["tracks"].dtype == r.BALLS
    assert specs["frames"].dtype == r.FRAME and specs["events"].dtype == r.EVENT


def test_every_record_starts_with_seq_and_t_and_is_aligned():
    for spec in r.channel_specs(CFG):
        dt = spec.dtype
        assert dt.names[:2] == ("seq", "t"), spec.name
        assert dt.isalignedstruct and dt.itemsize % 8 == 0, spec.name


def test_every_layout_survives_the_log_sidecar():
    for spec in r.channel_specs(CFG):
        back = from_description(json.loads(json.dumps(describe(spec.dtype))))
        assert back == spec.dtype and back.itemsize == spec.dtype.itemsize, spec.name


def test_stats_fit_the_status_record():
    assert set(r.STATS) == set(r.PROCESSES)
    assert r.STATUS["stats"].shape == (r.N_STATS,)
    for name, keys in r.STATS.items():
        assert len(keys) == len(set(keys)) <= r.N_STATS, name


def test_code_tables_match_the_library():
    assert tuple(m.value for m in Mode) == r.MODES
    assert len(r.COMMAND_NAMES) == r.FLUSH + 1
    assert r.COMMAND_NAMES[r.RUN] == "run" and r.COMMAND_NAMES[r.SHUTDOWN] == "shutdown"
    assert r.STATE_NAMES[r.FAULT] == "fault" and r.STATE_NAMES[r.READY] == "ready"
    assert len(set(r.DECISIONS)) == len(r.DECISIONS)


def test_record_sizes_match_the_size_constants():
    assert r.FRAME["markers"].shape == (r.MAX_MARKERS, 3)
    assert r.BALLS["pos"].shape == (r.MAX_TRACKS, 3)
    assert r.TRUTH["pos"].shape == (r.MAX_VISIBLE, 3)
    assert r.STATUS["message"].itemsize == int(r.TEXT[1:]) == 160


def test_plan_dtype_of_two_knots():
    dt = r.plan_dtype(2)
    assert dt["knots"].shape == (2,) and dt["jerks"].shape == (1, 4)


# -- text fields -----------------------------------------------------------------------------


def test_text_cuts_to_the_field():
    assert r.text("hello") == b"hello"
    assert r.text("x" * 200) == b"x" * 160
    assert r.text("abcdef", 4) == b"abcd"
    assert r.untext(b"abc") == "abc" and r.untext(np.bytes_(b"abc")) == "abc"


def test_text_does_not_split_a_character():
    cut = r.text("a" + "é" * 10, 4)  # 'é' is two bytes: "a", "é" and half of the next
    assert len(cut) <= 4
    assert r.untext(cut) == "aé"


def test_text_survives_a_record_field():
    rec = np.zeros(1, r.NOTE)
    rec["message"] = r.text("safe stop: " + "∆" * 80)  # 3 bytes each: cut at 160
    back = r.untext(rec[0]["message"])
    assert back.startswith("safe stop: ∆") and "\ufffd" not in back
    assert len(back.encode()) <= 160
    rec["kind"] = r.text("fault", 16)
    assert r.untext(rec[0]["kind"]) == "fault"


def test_untext_replaces_bad_bytes():
    assert r.untext(b"ok\xff") == "ok\ufffd"


# NUL is left out: fixed-size numpy bytes drop trailing NULs (the fields are text)
texts = st.text(st.characters(blacklist_characters="\x00", blacklist_categories=("Cs",)),
                max_size=120)


@settings(max_examples=80, deadline=None)
@given(texts, st.sampled_from([8, 12, 16, 24, 80, 160]))
def test_text_round_trip_is_a_prefix(value, size):
    cut = r.text(value, size)
    assert len(cut) <= size
    back = r.untext(cut)
    assert value.startswith(back)
    assert len(value.encode()) <= size or len(back.encode()) > size - 4  # cut at most 3 bytes
    if len(value.encode()) <= size:
        assert back == value
    rec = np.zeros(1, np.dtype(f"S{size}"))
    rec[0] = cut
    assert r.untext(rec[0]) == back
