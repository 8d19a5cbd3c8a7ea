"""``spinewalk gait --feedback``: the closed loop of a step-to-step feedback law about the cycle the
command finds, with its multipliers beside the open loop's (spinewalk.control does the work;
docs/model.md, "Feedback controllers").

The options are checked before any work, so that a wrong name or a NaN gain costs no Newton
solve; every check raises a ParameterError that names its option (exit 2 on the command line).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Any

import typer
from rich.table import Table

from ..model.params import Config, ParameterError
from .common import check_finite, check_positive, fmt, summary_table

FEEDBACKS = ("lqr", "speed")

FeedbackOpt = Annotated[str | None, typer.Option(
    "--feedback", help="close the loop with a step-to-step feedback law on the phase "
                       "controller's strokes and print the closed loop's multipliers beside the "
                       "open loop's: lqr (discrete LQR on the cycle's exact return-map "
                       "Jacobian) or speed (A_{n+1} = A_n + gain (v_ref - v_n)); period 1 only; "
                       "default: none (docs/how-to/control.md)", show_default=False)]
FeedbackOnOpt = Annotated[str | None, typer.Option(
    "--feedback-on", help="--feedback: the corrections the law sets, comma-separated, e.g. "
                          "A_bottom,A_top (amplitudes A_top, A_front, A_bottom, A_rear, T_rear, "
                          "T_front; phases psi_top ... psi_T_front), each on a driven actuator; "
                          "default: the amplitudes of the driven actuators", show_default=False)]
QOpt = Annotated[float | None, typer.Option(
    "--q", help="--feedback lqr: weight of the state (section coordinates and corrections) in "
                "the cost sum q |dz|^2 + q |m|^2 + r |u|^2; default 1", show_default=False)]
ROpt = Annotated[float | None, typer.Option(
    "--r", help="--feedback lqr: weight of the new corrections u in the cost; default 1",
    show_default=False)]
GainOpt = Annotated[float | None, typer.Option(
    "--gain", help="--feedback speed: the gain k_v, in each correction's unit per m/s (m, N m or "
                   "rad per m/s); its sign decides stability; required", show_default=False)]
VRefOpt = Annotated[float | None, typer.Option(
    "--v-ref", help="--feedback speed: the target speed v_ref [m/s]; default: the open loop's "
                    "cycle speed", show_default=False)]


@dataclass(frozen=True)
class FeedbackRequest:
    """A feedback law as the options ask for it, checked: its kind, corrections and parameters
    (``v_ref`` None: the open loop's cycle speed)."""

    kind: str
    names: tuple[str, ...]
    q: float = 1.0
    r: float = 1.0
    gain: float = math.nan
    v_ref: float | None = None

    def parameters(self) -> dict[str, Any]:
        if self.kind == "lqr":
            return {"q": self.q, "r": self.r}
        return {"gain": self.gain, "v_ref": self.v_ref}


def check_feedback(kind: str | None, on: str | None, q: float | None, r: float | None,
                   gain: float | None, v_ref: float | None, period: int,
                   config: Config) -> FeedbackRequest | None:
    """The feedback law the options ask for, or None without --feedback; a ParameterError naming
    the option for anything that cannot run."""
    own = {"lqr": ("--q", "--r"), "speed": ("--gain", "--v-ref")}
    values = {"--feedback-on": on, "--q": q, "--r": r, "--gain": gain, "--v-ref": v_ref}
    if kind is None:
        given = [option for option, value in values.items() if value is not None]
        if given:
            raise ParameterError(f"{given[0]} needs --feedback ({' or '.join(FEEDBACKS)})")
        return None
    if kind not in FEEDBACKS:
        raise ParameterError(f"--feedback must be one of {', '.join(FEEDBACKS)}, got '{kind}'")
    for other, options in own.items():
        for option in options:
            if other != kind and values[option] is not None:
                raise ParameterError(f"{option} is an option of --feedback {other}, not of "
                                     f"--feedback {kind}")
    if period != 1:
        raise ParameterError(f"--feedback: the law decides at every front touchdown, so its "
                             f"closed loop is a period-1 cycle; leave out --period {period}")
    names = _corrections(kind, on, config)
    if kind == "lqr":
        return FeedbackRequest(kind, names, q=check_positive("--q", 1.0 if q is None else q),
                               r=check_positive("--r", 1.0 if r is None else r))
    if gain is None:
        raise ParameterError("--feedback speed needs --gain (the gain k_v, in each correction's "
                             "unit per m/s)")
    check_finite("--gain", gain)
    if v_ref is not None:
        check_positive("--v-ref", v_ref)
    return FeedbackRequest(kind, names, gain=float(gain), v_ref=v_ref)


def _corrections(kind: str, on: str | None, config: Config) -> tuple[str, ...]:
    """The corrections of --feedback-on (default: the driven actuators' amplitudes), checked
    against the controller and the actuators it drives."""
    from ..control.stepper import CORRECTIONS, check_corrections

    act = config.actuation
    if act.controller != "phase":
        raise ParameterError(f"--feedback {kind} corrects the phase controller's strokes: set "
                             f"controller = phase (--set controller=phase) with a nonzero "
                             f"amplitude, e.g. --set A_bottom=0.001; the controller is "
                             f"'{act.controller}'")
    if on is None:
        names = tuple(CORRECTIONS[j] for j in act.driven_actuators)
        if not names:
            raise ParameterError(f"--feedback {kind}: the phase controller drives no actuator; "
                                 f"give one a nonzero amplitude, e.g. --set A_bottom=0.001")
        return names
    names = tuple(name.strip() for name in on.split(","))
    if not all(names):
        raise ParameterError(f"--feedback-on '{on}' has an empty name; give the corrections "
                             f"comma-separated, e.g. A_bottom,A_top")
    try:
        check_corrections(config, names)
    except ParameterError as err:
        raise ParameterError(f"--feedback-on {on}: {err}") from None
    return names


@dataclass(frozen=True)
class FeedbackResult:
    """The law built about the open loop's cycle and its closed loop (spinewalk.control's
    ClosedLoop)."""

    request: FeedbackRequest
    config: Config
    v_ref: float | None  # the speed law's target as used [m/s]; None for LQR
    closed: Any  # spinewalk.control.linear.ClosedLoop

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the law, the closed loop's fixed point, period, speed and multipliers, with
        the open loop's multipliers at the same strokes (``spinewalk gait --json``'s
        ``closed_loop``)."""
        from ..analysis.section import SECTION_COORDS

        cl, law = self.closed, self.closed.law
        config = self.config
        lam = config.walker.step_length
        params = self.request.parameters()
        if self.request.kind == "speed":
            params["v_ref"] = self.v_ref
        return {
            "law": self.request.kind,
            "corrections": list(law.names),
            **params,
            "K": law.K.tolist(),
            "K_columns": list(SECTION_COORDS),
            "D": law.D.tolist(),
            "k_v": law.k_v.tolist(),
            "z_ref": dict(zip(SECTION_COORDS, map(float, law.z_ref))),
            "period": 1,
            "fixed_point": {**dict(zip(SECTION_COORDS, map(float, cl.z))),
                            "theta_f": config.walker.phi - config.walker.alpha0,
                            "gap_m": cl.gap_m},
            "memory": dict(zip(law.names, map(float, cl.m))),
            "state": closed_loop_state(law),
            "step_period_s": cl.tau_s,
            "speed_mps": lam / cl.tau_s,
            "multipliers": [[float(m.real), float(m.imag)] for m in cl.multipliers],
            "multiplier_moduli": [float(abs(m)) for m in cl.multipliers],
            "spectral_radius": cl.spectral_radius,
            "stable": cl.stable,
            "open_loop_multipliers": [[float(m.real), float(m.imag)]
                                      for m in cl.open_loop_multipliers],
            "open_loop_spectral_radius": cl.open_loop_spectral_radius,
        }


def closed_loop_state(law) -> list[str]:
    """The coordinates of the closed loop's state on the section, in the Jacobian's order: the
    section coordinates, the memory (the corrections at the touchdown), and the last step's
    period for a law that reads the speed."""
    from ..analysis.section import SECTION_COORDS

    return [*SECTION_COORDS, *(f"m_{n}" for n in law.names),
            *(["step_period_s"] if law.uses_speed else [])]


def close_loop(cycle, request: FeedbackRequest) -> FeedbackResult:
    """The law of ``request`` about the open-loop ``cycle`` (a period-1 LimitCycle) and the
    closed loop's cycle near it (Newton on the closed loop's map, spinewalk.control.closed_loop).
    A design or a Newton solve that fails is a ParameterError naming --feedback."""
    import numpy as np

    from ..control.laws import speed_law
    from ..control.linear import closed_loop, lqr_law

    config = cycle.config
    v_ref = None
    option = f"--feedback {request.kind}"
    if request.kind == "lqr":
        try:
            law, _ = lqr_law(config, cycle, request.names, q=request.q, r=request.r)
        except (np.linalg.LinAlgError, ValueError) as err:
            raise ParameterError(f"{option}: no LQR gain on {','.join(request.names)} ({err}); "
                                 f"correct other strokes (--feedback-on) or change --q / "
                                 f"--r") from None
    else:
        v_ref = cycle.speed_mps if request.v_ref is None else request.v_ref
        law = speed_law(request.names, request.gain, v_ref)
    try:
        closed = closed_loop(config, law, cycle)
    except ParameterError as err:
        raise ParameterError(f"{option}: no closed-loop cycle near the open loop's: "
                             f"{err}") from None
    return FeedbackResult(request, config, v_ref, closed)


def _describe_law(d: dict[str, Any]) -> str:
    if d["law"] == "lqr":
        return f"discrete LQR, q {d['q']:g}, r {d['r']:g}"
    return f"speed law, gain {d['gain']:g}, v_ref {d['v_ref']:.6g} m/s"


def closed_loop_tables(result: FeedbackResult, open_cycle: dict[str, Any]) -> list[Table]:
    """The closed loop's summary (with the open loop's spectral radius at the closed loop's
    strokes, which differ from ``open_cycle``'s where the cycle needs a correction), the two
    cycles' multipliers side by side (each by decreasing modulus; the closed loop's state has the
    corrections' memory too, and the step period for the speed law, so it has more) and the law's
    gains."""
    d = result.to_dict()
    summary = {
        "law": _describe_law(d), "corrections": ",".join(d["corrections"]), "period": 1,
        "stable": d["stable"], "speed_mps": d["speed_mps"],
        "step_period_s": d["step_period_s"], "gap_m": d["fixed_point"]["gap_m"],
        "spectral_radius": d["spectral_radius"],
        "open_loop_spectral_radius": d["open_loop_spectral_radius"],
        **{f"memory {name}": value for name, value in d["memory"].items()},
    }
    tables = [summary_table(summary, "closed loop: the cycle under the feedback law")]
    mult = Table(title="Floquet multipliers: open loop | closed loop", header_style="bold")
    for col in ("open re", "open im", "open |mu|", "closed re", "closed im", "closed |mu|"):
        mult.add_column(col, justify="right")
    rows = max(len(open_cycle["multipliers"]), len(d["multipliers"]))

    def cells(mus, moduli, j):
        if j >= len(mus):
            return ["", "", ""]
        (re, im), mod = mus[j], moduli[j]
        return [f"{re:.8f}", f"{im:.8f}", f"{mod:.8f}"]

    for j in range(rows):
        mult.add_row(*cells(open_cycle["multipliers"], open_cycle["multiplier_moduli"], j),
                     *cells(d["multipliers"], d["multiplier_moduli"], j))
    tables.append(mult)
    gains = Table(title="the law's gains: u = D m - K (z - z_ref) + k_v (v_ref - v)",
                  header_style="bold")
    gains.add_column("gain")
    for name in d["corrections"]:
        gains.add_column(f"u {name}", justify="right")
    rows = [*((f"K {c}", [k[j] for k in d["K"]]) for j, c in enumerate(d["K_columns"])),
            *((f"D m_{n}", [row[j] for row in d["D"]]) for j, n in enumerate(d["corrections"])),
            ("k_v", d["k_v"])]
    for label, values in rows:
        gains.add_row(label, *(fmt(v) for v in values))
    tables.append(gains)
    return tables
