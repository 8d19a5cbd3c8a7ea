"""What the paper reports, and the types of one reproduction (:mod:`spinewalk.studies.reproduce`).

The paper's named points (section III-B) in its own coordinates, the grids of a full or a
``--quick`` reproduction (:class:`Plan`), one claim set against our numbers (:class:`Claim`) and
what a reproduction made (:class:`Reproduction`): shared by the runs (``reproduce``), the claims
(``claims``) and report.md (``report``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import xarray as xr

# What the paper reports (section III-B), in its own coordinates.
PAPER_PEAKS = ((135.0, 7 / 15), (150.0, 12 / 15))  # "alpha = 135 deg, kappa = 46.7 %" and 150/80
PAPER_VALLEY = (120.0, 9 / 15)  # "alpha = 120 deg and kappa = 60 %"
PAPER_BEST = (150.0, 12 / 15)  # Fig. 6: "the best performance point"
FIG8_K = (200.0, 500.0, 1000.0, 2000.0)  # N/m
TRACE_SECONDS = 3.0  # Fig. 6 and 7 show the last 3 s


@dataclass(frozen=True)
class Plan:
    """The grids and sizes of one reproduction (full, or --quick)."""

    quick: bool
    alpha: list[float]
    kappa: list[float]
    ratios: list[float]
    gif_seconds: float
    gif_fps: float

    @classmethod
    def make(cls, quick: bool) -> Plan:
        if quick:
            # Coarse, but holding the paper's named points (135/46.7 %, 150/80 %, 120/60 %).
            return cls(True, [90.0, 105.0, 120.0, 135.0, 150.0, 165.0],
                       [i / 15 for i in (1, 3, 5, 7, 9, 12, 14)],
                       [0.5, 1.0, 2.0, 3.0, 4.0], 1.5, 8.0)
        return cls(False, [float(a) for a in range(90, 180, 5)],
                   [i / 15 for i in range(1, 15)],  # d = 0.1..1.4 m over L = 1.5 m
                   [round(0.2 * i, 10) for i in range(1, 26)], 3.0, 20.0)


@dataclass
class Claim:
    """One statement of the paper set against what this model shows."""

    topic: str
    paper: str
    ours: str
    verdict: str  # "agrees", "partly", "differs"


@dataclass
class Reproduction:
    """What :func:`~spinewalk.studies.reproduce.reproduce` made: the data, the figures, the claims
    and report.md."""

    out: Path
    report: Path
    files: list[Path]
    fig4: xr.Dataset
    fig8: xr.Dataset
    best: dict[str, Any]
    valley: dict[str, Any]
    claims: list[Claim]
    timings: dict[str, float] = field(default_factory=dict)
    params: dict[str, Any] = field(default_factory=dict)  # the parameters not swept (overrides)
    command: str = "spinewalk reproduce"  # how it was made, for report.md
    agreement: dict[str, float] = field(default_factory=dict)  # studies.agreement's features


def pct(kappa: float) -> str:
    """kappa as the paper writes it: a percentage with one decimal."""
    return f"{100 * kappa:.1f} %"
