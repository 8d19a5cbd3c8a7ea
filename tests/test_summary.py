"""The summary schema: Trajectory.summary() follows spinewalk.summary.SUMMARY_FIELDS exactly."""

from __future__ import annotations

import numpy as np
import pytest

import spinewalk as sw
from spinewalk import summary as S
from spinewalk.model.outcomes import Cause, Outcome


@pytest.fixture(scope="module")
def walking():
    return sw.simulate(t_end=10, output_rate=0)


def test_summary_keys_are_the_schema_in_its_order(walking):
    """A walking run's summary has exactly the schema's fields, in the schema's order."""
    assert tuple(walking.summary()) == S.SUMMARY_NAMES


def test_an_unknown_or_missing_key_is_an_error(walking):
    """check_summary refuses an extra key (it is not silently dropped) and a missing one."""
    s = walking.summary()
    with pytest.raises(S.SummaryError, match="unknown \\['speed'\\]"):
        S.check_summary({**s, "speed": 1.0})
    del s["phase_lag"]
    with pytest.raises(S.SummaryError, match="missing \\['phase_lag'\\]"):
        S.check_summary(s)


def test_value_types_are_checked(walking):
    """A value of the wrong type, or None in a field that is always defined, is an error."""
    s = walking.summary()
    with pytest.raises(S.SummaryError, match="n_steps_front"):
        S.check_summary({**s, "n_steps_front": 3.5})
    with pytest.raises(S.SummaryError, match="t_end_s"):
        S.check_summary({**s, "t_end_s": None})


def test_a_failed_run_has_none_only_where_the_schema_allows():
    """A collapse (alpha 170, kappa 0.9 collapses within 1 s) leaves the walking measures
    undefined (None), which the schema marks nullable; the rest is defined."""
    traj = sw.simulate(alpha=170, kappa=0.9, output_rate=0)
    assert traj.outcome is Outcome.COLLAPSED
    s = traj.summary()
    nones = {k for k, v in s.items() if v is None}
    assert "speed_mps" in nones
    assert nones <= {f.name for f in S.SUMMARY_FIELDS if f.nullable}


def test_stored_codes_read_back_as_enums(walking):
    """outcome and cause are stored as integer codes (dtype i1) that read back as the enums."""
    assert S.field("outcome").dtype == "i1" and S.field("cause").dtype == "i1"
    code = np.array([walking.outcome.code], dtype="i1")[0]
    assert Outcome.from_code(code) is walking.outcome
    cause = np.array([int(walking.cause)], dtype="i1")[0]
    assert Cause(cause) is walking.cause
    assert all(np.iinfo(np.int8).min <= int(c) <= np.iinfo(np.int8).max for c in Cause)


def test_field_lookup_and_markdown_table():
    """field() finds a field by name and names the known ones otherwise; the markdown table has
    a header, a rule and one row per field."""
    assert S.field("speed_mps").units == "m/s"
    with pytest.raises(KeyError, match="known: outcome, cause"):
        S.field("velocity")
    lines = S.markdown_table().strip().splitlines()
    assert len(lines) == 2 + len(S.SUMMARY_FIELDS)
    assert lines[2].startswith("| `outcome` |")
    assert S.label(S.field("speed_mps")) == "speed_mps [m/s]" and S.label(S.field("phase_lag")) == "phase_lag"


def test_docs_state_the_schema_as_it_is():
    """The reference's summary table (docs/reference/formats.md, written by
    tools/docs_reference.py from SUMMARY_FIELDS; tests/test_docs.py fails when it drifts) has a
    row per field, in the schema's order, so the docs cannot drift from the fields that
    Trajectory.summary(), the store and the CLI use."""
    from pathlib import Path

    text = (Path(__file__).parents[1] / "docs/reference/formats.md").read_text()
    section = text[text.index("## The run summary (JSON)"):text.index("## Outcomes and causes")]
    rows = [line.split("|")[1].strip().strip("`") for line in section.splitlines()
            if line.startswith("| `")]
    assert rows == list(S.SUMMARY_NAMES)
