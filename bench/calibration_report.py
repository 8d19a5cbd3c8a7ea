"""The calibration report (docs/reproduction/calibration.md) from the calibration studies.

Each study is made by ``spinewalk optimize`` over the readings of
``spinewalk.studies.calibration.READINGS`` (or a subset) with ``--objective paper_agreement:max``;
the commands are rebuilt from what each study stored and printed in the report. This script reads
every study named (``--study NAME:SAMPLER:SEED:WORKERS``, repeatable; default every study in
the storage) and writes, over all their readings together:

- how many readings each study holds, from which sampler, and the total;
- the best readings with their graded Fig. 4 features, beside the ``model`` reading's;
- which unknowns matter (Optuna's PED-ANOVA importances of the agreement score), per study;
- the paper's claims, verdict by verdict, for ``model`` and for the best ``--claims-top``
  readings by score, from ``spinewalk reproduce`` runs: ``model`` in ``--model-out``, the
  readings in ``--scratch``; the one with the most claims agreeing (then the higher score) is
  ``paper-fit``, reproduced again in ``--fit-out`` (the stores resume: empty ``--fit-out`` of
  its Zarr stores when ``paper-fit`` changes);
- per feature, the best value any reading reached, and the trade-off between the failure
  regions and walking elsewhere that explains which claims no reading reproduces.

    .venv/bin/python bench/calibration_report.py \\
        --storage sqlite:///out/calibration.db \\
        --study fig4-readings:tpe:11:2 --study fig4-readings-random:random:12:1 \\
        --study fig4-readings-stall-speed:random:13:1 --out docs/reproduction/calibration.md \\
        --model-out out/reproduction --fit-out out/reproduction/paper-fit --workers 2 \\
        --note "how the studies were run (a line of the commands' section)"

The studies live in ``--storage`` (default ``sqlite:///out/calibration.db``; the report's last
section has the ``spinewalk optimize`` command of each). The ``reproduce`` runs write their sweep
stores beside their figures, so ``--model-out`` and ``--fit-out`` belong outside docs/; copy their
``report.md``, figures and GIF into docs/reproduction/ (and docs/reproduction/paper-fit/) and
recompress them with tools/compress_images.py (docs/how-to/rebuild-artefacts.md).
"""

from __future__ import annotations

import argparse
import math
import shlex
import sys
from dataclasses import dataclass
from pathlib import Path

import optuna

from spinewalk.studies.agreement import FEATURES, SPEED_SCALE, agreement_score, fig4_agreement
from spinewalk.studies.calibration import READINGS
from spinewalk.studies.reproduce import reproduce

FAILURE_FEATURES = ("collapse_upper_middle", "stop_bottom_right", "tip_bottom_left")


@dataclass(frozen=True)
class Reading:
    """One complete trial of a calibration study: a reading and its graded Fig. 4."""

    study: str
    number: int
    score: float
    params: dict
    measures: dict

    def feature(self, name: str) -> float:
        return self.measures.get(f"agreement_{name}") or 0.0


@dataclass(frozen=True)
class StudyInfo:
    name: str
    sampler: str
    seed: str
    workers: str
    study: optuna.Study
    readings: list[Reading]


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v).lower() if isinstance(v, bool) else str(v)


def load_studies(storage: str, specs: list[str]) -> list[StudyInfo]:
    """The studies ``NAME:SAMPLER:SEED:WORKERS`` (default: every study in ``storage``, how it
    was run unknown)."""
    specs = specs or [f"{name}:?:?:?" for name in optuna.get_all_study_names(storage)]
    out = []
    for spec in specs:
        name, sampler, seed, workers = (spec.split(":") + ["?"] * 3)[:4]
        study = optuna.load_study(study_name=name, storage=storage)
        done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
        readings = [Reading(name, t.number, t.values[0], dict(t.params),
                            t.user_attrs.get("spinewalk", {}).get("measures", {})) for t in done]
        out.append(StudyInfo(name, sampler, seed, workers, study, readings))
    return out


def command_of(info: StudyInfo, storage: str) -> str:
    """The ``spinewalk optimize`` command of a study in ``storage``, rebuilt from the space it
    stored."""
    rec = info.study.user_attrs.get("spinewalk_search", {})
    specs = []
    for p in rec.get("space", []):
        if p["kind"] == "choice":
            specs.append(f"{p['name']}=" + ",".join(_fmt(c) for c in p["choices"]))
        else:
            tail = {"int": ":int", "log": ":log"}.get(p["kind"], "")
            specs.append(f"{p['name']}={_fmt(p['low'])}:{_fmt(p['high'])}{tail}")
    lines = [f"spinewalk optimize --storage {storage} --study {info.name}",
             f"  --sampler {info.sampler} --seed {info.seed} --workers {info.workers} "
             f"--trials {len(info.readings)}"]
    for i in range(0, len(specs), 4):
        lines.append("  " + " ".join(f"--param {s}" for s in specs[i:i + 4]))
    lines.append("  " + " ".join(f"--objective {o}" for o in rec.get("objectives", [])))
    return " \\\n".join(lines)


def studies_section(infos: list[StudyInfo], storage: str) -> list[str]:
    total = sum(len(i.readings) for i in infos)
    lines = [f"**{total} readings** evaluated on the full 252-cell Fig. 4 grid (alpha 90..175 deg "
             f"x kappa 1/15..14/15, 40 s each), in these studies of `{storage}` (the commands "
             "at the end make it):", "",
             "| study | sampler | seed | workers | complete readings | trials in all | "
             "best score | parameters searched |", "| --- " * 8 + "|"]
    for i in infos:
        best = max((r.score for r in i.readings), default=float("nan"))
        searched = ", ".join(f"`{p}`" for p in i.study.best_trial.params)
        lines.append(f"| `{i.name}` | {i.sampler} | {i.seed} | {i.workers} | {len(i.readings)} | "
                     f"{len(i.study.trials)} | {best:.3f} | {searched} |")
    by_sampler: dict[str, int] = {}
    for i in infos:
        by_sampler[i.sampler] = by_sampler.get(i.sampler, 0) + len(i.readings)
    lines += ["", "By sampler: " + ", ".join(f"{s} {n}" for s, n in by_sampler.items())
              + f"; {total} in all. A parameter a study did not search kept the model's "
              "default there (`stall_speed` 0: off), shown as `-` below."]
    return lines


def best_table(readings: list[Reading], f_model: dict, top: int) -> list[str]:
    names = list(READINGS)
    lines = ["| rank | study | trial | score | " + " | ".join(f"`{n}`" for n in names) + " | "
             + " | ".join(FEATURES) + " |", "| --- " * (4 + len(names) + len(FEATURES)) + "|"]
    for rank, r in enumerate(readings[:top], 1):
        lines.append(f"| {rank} | `{r.study}` | {r.number} | {r.score:.3f} | "
                     + " | ".join(_fmt(r.params.get(n, "-")) for n in names) + " | "
                     + " | ".join(_fmt(r.feature(f)) for f in FEATURES) + " |")
    lines.append(f"| model | | | {agreement_score(f_model):.3f} | "
                 + " | ".join("default" for _ in names) + " | "
                 + " | ".join(_fmt(f_model[f]) for f in FEATURES) + " |")
    return lines


def importance_lines(infos: list[StudyInfo]) -> list[str]:
    lines = []
    for i in infos:
        try:
            imp = optuna.importance.get_param_importances(
                i.study, evaluator=optuna.importance.PedAnovaImportanceEvaluator())
            text = ", ".join(f"`{k}` {v:.2f}" for k, v in imp.items())
        except Exception as err:  # noqa: BLE001  (a report line, not a crash)
            text = f"(none: {err})"
        lines.append(f"- `{i.name}` ({i.sampler}, {len(i.readings)} readings): {text}.")
    return lines


def feature_table(infos: list[StudyInfo], readings, f_fit, f_model) -> list[str]:
    """Per feature: the best value over all readings and per study, and how many readings of
    each study reach 0.5 (half of a failure region right, or a strict extremum)."""
    head = " | ".join(f"best in `{i.name}` (readings >= 0.5)" for i in infos)
    lines = [f"| feature | best over all | {head} | in the best reading | model |",
             "| --- " * (4 + len(infos)) + "|"]
    for f in FEATURES:
        per = " | ".join(f"{max((r.feature(f) for r in i.readings), default=0):.3f} "
                         f"({sum(r.feature(f) >= 0.5 for r in i.readings)})" for i in infos)
        top = max(r.feature(f) for r in readings)
        lines.append(f"| {f} | {top:.3f} | {per} | {f_fit[f]:.3f} | {f_model[f]:.3f} |")
    return lines


def tradeoff_rows(readings: list[Reading]) -> list[tuple[str, list[Reading]]]:
    stop, tip, coll = (lambda r: r.feature("stop_bottom_right") >= 0.5,
                       lambda r: r.feature("tip_bottom_left") >= 0.5,
                       lambda r: r.feature("collapse_upper_middle") >= 0.5)
    return [("stop_bottom_right >= 0.5", [r for r in readings if stop(r)]),
            ("tip_bottom_left >= 0.5", [r for r in readings if tip(r)]),
            ("collapse_upper_middle >= 0.5", [r for r in readings if coll(r)]),
            ("stop and tip both >= 0.5", [r for r in readings if stop(r) and tip(r)]),
            ("all three >= 0.5", [r for r in readings if stop(r) and tip(r) and coll(r)]),
            ("any failure region >= 0.5 and rest_walking >= 0.5",
             [r for r in readings if (stop(r) or tip(r) or coll(r))
              and r.feature("rest_walking") >= 0.5]),
            ("stop or tip >= 0.5 and rest_walking >= 0.5",
             [r for r in readings if (stop(r) or tip(r)) and r.feature("rest_walking") >= 0.5])]


def tradeoff_table(readings: list[Reading]) -> list[str]:
    lines = ["| readings with | how many | best rest_walking among them | their best score |",
             "| --- | --- | --- | --- |"]
    for label, rows in tradeoff_rows(readings):
        if rows:
            lines.append(f"| {label} | {len(rows)} | "
                         f"{max(r.feature('rest_walking') for r in rows):.3f} | "
                         f"{max(r.score for r in rows):.3f} |")
        else:
            lines.append(f"| {label} | 0 | - | - |")
    return lines


def claims_table(runs: list[tuple[str, object]]) -> list[str]:
    """Each claim's verdict for ``model`` and each reproduced reading, and how many agree."""
    lines = ["| claim | the paper | " + " | ".join(name for name, _ in runs) + " |",
             "| --- " * (2 + len(runs)) + "|"]
    for k, claim in enumerate(runs[0][1].claims):
        lines.append(f"| {claim.topic} | {claim.paper} | "
                     + " | ".join(rep.claims[k].verdict for _, rep in runs) + " |")
    counts = ", ".join(f"{name} {sum(c.verdict == 'agrees' for c in rep.claims)}"
                       for name, rep in runs)
    return lines + ["", f"Claims that agree (of {len(runs[0][1].claims)}): {counts}."]


#: What each claim needs to agree (spinewalk/studies/claims.py, VERDICT_RULES), by index.
NEEDS = {2: "a local minimum among its 8 neighbours and in the slowest quarter of walking cells",
         3: "our fastest walking cell at the paper's best cell and our slowest at its valley",
         5: "'stalled' in more than half of the bottom-right third",
         8: "period-2 both at the paper's valley cell and at our slowest cell",
         9: "the trough within 0.1 step periods of the peak at the paper's best point and at "
            "our fastest cell",
         10: "the valley's largest |tension| 1.5 times the best point's, for the paper's points "
             "and for ours",
         12: "k = 200 period-1 at first, then period-2 or multi-period as m/m_l grows, the "
             "other k period-1"}

#: The claims (in evaluate_claims' order) that a Fig. 4 feature grades, for every reading.
CLAIM_FEATURES = {0: "peak_135", 1: "peak_150", 2: "valley_120", 4: "collapse_upper_middle",
                  5: "stop_bottom_right", 6: "tip_bottom_left", 7: "gait_best",
                  8: "gait_valley"}


def _over_all(readings: list[Reading], f: str) -> str:
    strict = f.startswith(("peak", "valley"))
    hits = [r for r in readings if (r.feature(f) > 0.5 if strict else r.feature(f) >= 0.5)]
    what = "a strict extremum" if strict else ("right" if f.startswith("gait")
                                               else "at least half right")
    tail = (f", walking in at most {max(r.feature('rest_walking') for r in hits):.1%} of the "
            "other thirds" if hits and f in FAILURE_FEATURES else "")
    return f"over all {len(readings)} readings, `{f}` is {what} in {len(hits)}{tail}"


def never_agreeing(runs: list[tuple[str, object]], fit, readings: list[Reading]) -> list[str]:
    """The claims that no reproduced reading (nor model) gets to "agrees", with what the
    ``paper-fit`` reading (``fit``) shows instead and, where a Fig. 4 feature grades the claim,
    how many of all the readings get that feature."""
    topics = [c.topic for c in runs[0][1].claims]
    assert [topics[k].split(" (")[0] for k in (0, 2, 5, 8)] == [
        "Fig. 4 peak", "Fig. 4 valley", "failures, bottom-right of Fig. 4(b)",
        "gait in the valley"], "CLAIM_FEATURES no longer matches evaluate_claims' order"
    lines = []
    for k, claim in enumerate(runs[0][1].claims):
        if all(rep.claims[k].verdict != "agrees" for _, rep in runs):
            extra = f"; {_over_all(readings, CLAIM_FEATURES[k])}" if k in CLAIM_FEATURES else ""
            needs = f" It needs {NEEDS[k]}." if k in NEEDS else ""
            lines.append(f"- **{claim.topic}** ({claim.paper}).{needs} `paper-fit`: "
                         f"{fit.claims[k].ours}{extra}.")
    return lines


def summary_lines(infos, readings, runs, rank: int, fit) -> list[str]:
    n_claims = len(fit.claims)
    never = [c.topic for k, c in enumerate(runs[0][1].claims)
             if all(rep.claims[k].verdict != "agrees" for _, rep in runs)]
    return [f"**In short.** {len(readings)} readings on the full Fig. 4 grid "
            f"({', '.join(f'{len(i.readings)} {i.sampler} in `{i.name}`' for i in infos)}). "
            "The highest "
            f"graded score is {readings[0].score:.3f} of 9, a reading that agrees with "
            f"{_agreeing(runs[1][1])} of {n_claims} claims; `paper-fit` (#{rank} by score, "
            f"{readings[rank - 1].score:.3f}) agrees with {_agreeing(fit)} of {n_claims}, "
            f"`model` with {_agreeing(runs[0][1])}. The target of the calibration (all three failure "
            "regions, two of the three extrema, both gaits, 9 of 14 claims) is not reached. "
            f"No reading reproduced here (`model` and {len(runs) - 1} readings) agrees "
            f"on: {'; '.join(never)}. The evidence is in the last sections."]


def _agreeing(rep) -> int:
    return sum(c.verdict == "agrees" for c in rep.claims)


def _has(r: Reading, f: str) -> bool:
    """Whether reading ``r`` gets feature ``f``: an extremum strict, a failure third at least
    half right, a gait right."""
    return r.feature(f) > 0.5 if f.startswith(("peak", "valley")) else r.feature(f) >= 0.5


def chosen_readings(readings: list[Reading], top: int) -> list[tuple[int, str]]:
    """What to reproduce, as (index by score, why): the best ``top`` by score, then for each
    Fig. 4 feature that none of those gets, the best reading by score that gets it and walks
    somewhere (a sweep where nothing walks has no gait to trace)."""
    out = [(k, "") for k in range(min(top, len(readings)))]
    for f in dict.fromkeys(CLAIM_FEATURES.values()):
        if any(_has(readings[k], f) for k, _ in out):
            continue
        k = next((k for k, r in enumerate(readings)
                  if _has(r, f) and (r.measures.get("walking_share") or 0) > 0), None)
        if k is not None:
            out.append((k, f"best with `{f}`"))
    return out


def reproduce_runs(readings, args):
    """``model`` and the readings of :func:`chosen_readings` reproduced (Fig. 4-8 and the
    traces); the one with the most claims agreeing (then the higher score) is the preset
    ``paper-fit`` and is reproduced again into ``--fit-out``. Returns (runs, its index by
    score, its Reproduction)."""
    runs = [("model", reproduce(args.model_out, workers=args.workers))]
    chosen = chosen_readings(readings, args.claims_top)
    for k, why in chosen:
        rep = reproduce(args.scratch / f"reading-{k + 1}", workers=args.workers,
                        params=readings[k].params)
        runs.append((f"#{k + 1}" + (f" ({why})" if why else ""), rep))
    slot = max(range(1, len(runs)),
               key=lambda i: (_agreeing(runs[i][1]), readings[chosen[i - 1][0]].score))
    best = chosen[slot - 1][0]
    fit = reproduce(args.fit_out, workers=args.workers, params=readings[best].params,
                    command="spinewalk reproduce --preset paper-fit")
    runs[slot] = (runs[slot][0] + " paper-fit", fit)
    return runs, best + 1, fit


def _args() -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--storage", default="sqlite:///out/calibration.db",
                    help="the studies' storage (default: sqlite:///out/calibration.db)")
    ap.add_argument("--study", action="append", default=[],
                    help="NAME:SAMPLER:SEED:WORKERS, repeatable (default: every study)")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--model-out", type=Path, required=True)
    ap.add_argument("--fit-out", type=Path, required=True)
    ap.add_argument("--scratch", type=Path, default=Path("/tmp/calibration-readings"),
                    help="where the readings after the best are reproduced")
    ap.add_argument("--top", type=int, default=10)
    ap.add_argument("--claims-top", type=int, default=8)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--note", action="append", default=[],
                    help="a line for the commands' section (how the studies were run)")
    return ap.parse_args()


def main() -> None:
    args = _args()

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    infos = load_studies(args.storage, args.study)
    readings = sorted((r for i in infos for r in i.readings), key=lambda r: -r.score)
    best = readings[0]
    print(f"{len(readings)} readings; best {best.score:.4f} ({best.study} #{best.number}): "
          f"{best.params}")
    runs, rank, fit = reproduce_runs(readings, args)
    f_model, f_fit = fig4_agreement(runs[0][1].fig4), fig4_agreement(fit.fig4)
    print(f"paper-fit: #{rank} ({readings[rank - 1].study} #{readings[rank - 1].number}), "
          f"{_agreeing(fit)} claims agree")
    lines = ["# Calibration: which readings of the paper reproduce its Fig. 4-8", "",
             "Made by `bench/calibration_report.py` (its header has the command).", "",
             *summary_lines(infos, readings, runs, rank, fit), "",
             *studies_section(infos, args.storage), "", "## The best readings", "",
             *best_table(readings, f_model, args.top), "", "## Which unknowns matter", "",
             "PED-ANOVA importances of the agreement score (Optuna), per study:", "",
             *importance_lines(infos), "",
             "## The paper's claims: model against the reproduced readings", "",
             "Each column is a full `spinewalk reproduce` (Fig. 4-8 and the 40 s traces) of "
             "a reading, by its rank in score (the table above has the best ten): the best "
             f"{args.claims_top} by score, then, for each Fig. 4 feature none of them gets, the "
             "best reading that gets it. The preset `paper-fit` is the one of them with "
             f"the most claims agreeing (then the higher score): #{rank}, "
             f"`{readings[rank - 1].study}` trial {readings[rank - 1].number}. The graded score "
             "weighs the nine Fig. 4 features only, so the top score need not agree with the "
             "most claims. Its report is [paper-fit/report.md](paper-fit/report.md), beside the "
             "model's [report.md](report.md).", "",
             *claims_table(runs), "",
             "## The best value of each feature over all readings", "",
             *feature_table(infos, readings, f_fit, f_model), "",
             "(`in the best reading`: in `paper-fit`.)", "",
             "## Why the failure regions do not come together", "",
             "From all the readings: the best `rest_walking` (share of the six other thirds "
             "that walk) among the readings that put a failure region where the paper has it.",
             "", *tradeoff_table(readings), "", *why_lines(readings), "",
             *features_at_once(readings), "",
             "## Do the paper's extrema stand out?", "", *extrema_lines(readings), "",
             "## Claims that no reading reproduces", "",
             f"No reproduced reading (`model` and the {len(runs) - 1} of the claims table) gets "
             "these to *agrees*. The Fig. 4 claims are graded for every reading (the tables "
             "above, and the count after each); the claims on Fig. 6-8 need the 40 s traces "
             "and the Fig. 8 sweep, which only the reproduced readings have.", "",
             *never_agreeing(runs, fit, readings), "", "## The studies' commands", "",
             "Run from the repository root, rebuilt from the space each study stored "
             "(`--trials`: the complete readings it holds).", "", *args.note, ""]
    for info in infos:
        lines += ["```bash", command_of(info, args.storage), "```", ""]
    lines += ["This report (its `reproduce` runs resume their stores):", "", "```bash",
              shlex.join([".venv/bin/python", "bench/calibration_report.py", *sys.argv[1:]]),
              "```", ""]
    args.out.write_text("\n".join(lines))
    print(f"wrote {args.out}")


def why_lines(readings: list[Reading]) -> list[str]:
    """The trade-off in words, every number from the readings."""
    rows = dict(tradeoff_rows(readings))

    def best(label, f="rest_walking"):
        return max((r.feature(f) for r in rows[label]), default=float("nan"))

    stop, tip = rows["stop_bottom_right >= 0.5"], rows["tip_bottom_left >= 0.5"]
    three = rows["all three >= 0.5"]
    return [f"So, over all {len(readings)} readings: in each of the {len(stop)} that stall in at "
            "least half of the bottom-right third, almost nothing else walks (at most "
            f"{best('stop_bottom_right >= 0.5'):.1%} of the other six thirds, in any of them): "
            "a spine that dissipates enough to stop the walker there stops or breaks it almost "
            "everywhere. "
            f"Tipping in the bottom-left goes with walking elsewhere more easily ({len(tip)} "
            f"readings, up to {best('tip_bottom_left >= 0.5'):.1%} walking elsewhere). The "
            f"{len(three)} readings with all three failure regions at least half right walk in "
            f"at most {best('all three >= 0.5'):.1%} of the rest. " + _top_stall(readings)]


def _top_stall(readings: list[Reading]) -> str:
    most = max(r.feature("stop_bottom_right") for r in readings[:10])
    if most == 0:
        return "None of the best ten by score stalls anywhere in the bottom-right third."
    return f"The best ten by score stall in at most {most:.1%} of the bottom-right third."


def _margin_mm(grade: float) -> float:
    """A peak's (valley's) margin over its best neighbour [mm/s], from its grade."""
    g = min(max(grade, 1e-12), 1 - 1e-12)
    return 1000 * SPEED_SCALE * math.log(g / (1 - g))


def extrema_lines(readings: list[Reading]) -> list[str]:
    """How far any reading's cell at each of the paper's extrema stands out, and how many
    readings get one, two or three of them as strict extrema (grade > 0.5)."""
    lines = ["| paper's point | readings where it is a strict extremum | largest margin over "
             "its neighbours [mm/s] | that reading's score |", "| --- | --- | --- | --- |"]
    for f in ("peak_135", "peak_150", "valley_120"):
        top = max(readings, key=lambda r: r.feature(f))
        lines.append(f"| {f} | {sum(r.feature(f) > 0.5 for r in readings)} | "
                     f"{_margin_mm(top.feature(f)):.1f} | {top.score:.3f} |")
    strict = [sum(r.feature(f) > 0.5 for f in ("peak_135", "peak_150", "valley_120"))
              for r in readings]
    lines += ["", "Readings with 0 / 1 / 2 / 3 of the paper's extrema strict: "
              + " / ".join(str(strict.count(n)) for n in range(4)) + "."]
    return lines


def features_at_once(readings: list[Reading]) -> list[str]:
    """How many of the nine Fig. 4 features any one reading gets (a feature at >= 0.5, the
    failure thirds more than half right, the extrema strict)."""
    def got(r):
        return sum((r.feature(f) > 0.5) if f.startswith(("peak", "valley"))
                   else r.feature(f) >= 0.5 for f in FEATURES)
    counts = [got(r) for r in readings]
    most = max(counts)
    best = [r for r, c in zip(readings, counts) if c == most]
    return [f"The most features any one reading gets at once (failure thirds at least half "
            f"right, rest_walking >= 0.5, extrema strict, gaits right): {most} of "
            f"{len(FEATURES)}, by {len(best)} reading(s), the best of them scoring "
            f"{max(r.score for r in best):.3f}. Readings by features got: "
            + ", ".join(f"{n}: {counts.count(n)}" for n in range(most + 1)) + "."]


if __name__ == "__main__":
    main()
