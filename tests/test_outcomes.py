"""Outcome and Cause: enums whose values are the kernel's codes and whose text is for people."""

from __future__ import annotations

import importlib
import json

import pytest

import spinewalk as sw
from spinewalk import _kernel as K
from spinewalk.model.outcomes import LEGACY_CAUSE_MESSAGES, Cause, Outcome


def test_cause_values_are_the_kernel_codes():
    """Each Cause's value is the integer the kernel returns for it (layout.EndCause and G_*), so
    that a stored code reads back with Cause(code)."""
    assert Cause.T_END == K.EndCause.T_END == -1
    assert Cause.SOLVER_FAILURE == -2 and Cause.EVENTS_FULL == -3 and Cause.FRONT_STEPS == -4
    assert Cause.INTERRUPTED == K.EndCause.INTERRUPTED
    assert Cause.BACK_REAR == K.G_BACK_R and Cause.FALL_FRONT == K.G_FALL_F
    assert [Cause(K.G_COLLAPSE + j) for j in range(4)] == [
        Cause.COLLAPSE_REAR_LOW, Cause.COLLAPSE_REAR_HIGH, Cause.COLLAPSE_FRONT_LOW,
        Cause.COLLAPSE_FRONT_HIGH]
    assert Cause.STALL_FRONT == K.G_STALL_F and Cause.RUNAWAY == K.G_RUNAWAY
    assert len({int(c) for c in Cause}) == len(Cause)  # no two members share a code


def test_a_guard_cause_names_its_guard():
    """A guard's Cause is the index of the guard of that name in the kernel's guard table
    (layout.GUARD_NAMES; a lift-off's guard is the normal force, "lift")."""
    guard_causes = [c for c in Cause if c >= 0]
    assert len(guard_causes) == 15
    for c in guard_causes:
        assert K.GUARD_NAMES[c] == c.name.lower().replace("lift_off", "lift")


def test_cause_messages_are_the_texts_stored_before():
    """The messages are the texts that summaries (and the sweep's cause table) carried before
    Cause existed, in the same order by code: regression pin of those texts."""
    assert LEGACY_CAUSE_MESSAGES[-1] == "reached t_end"
    assert LEGACY_CAUSE_MESSAGES[K.G_COLLAPSE + 1] == "rods cross above the rear rod's top"
    assert list(LEGACY_CAUSE_MESSAGES)[:4] == [-1, -2, -3, -4]
    assert Cause.INTERRUPTED not in LEGACY_CAUSE_MESSAGES


def test_str_of_a_cause_is_its_message_and_json_keeps_text():
    """str(cause) is the message; summary()["cause"] is that text (JSON), the enum is on the
    Trajectory."""
    traj = sw.simulate(t_end=1, output_rate=0)
    assert traj.cause is Cause.T_END and str(traj.cause) == "reached t_end"
    s = traj.summary()
    assert s["cause"] == "reached t_end" and json.loads(json.dumps(s))["cause"] == "reached t_end"


def test_outcome_is_reexported_and_maps_kernel_codes():
    """spinewalk.Outcome and spinewalk.simulate's Outcome are the class of model.outcomes, and
    every kernel outcome code maps to one member."""
    module = importlib.import_module("spinewalk.simulate")  # the module, not the function
    assert sw.Outcome is Outcome and module.Outcome is Outcome and module.Cause is Cause
    codes = (K.WALKING, K.FELL, K.COLLAPSED, K.STALLED, K.LIFTED_OFF, K.DIVERGED)
    assert [Outcome.from_code(c) for c in codes] == list(Outcome)


def test_an_unknown_code_is_an_error():
    """A code the kernel never returns is not silently given a made-up text."""
    with pytest.raises(ValueError):
        Cause(99)
