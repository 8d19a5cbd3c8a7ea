"""The calibration report (docs/reproduction/calibration.md) from a calibration study.

The study is made by ``spinewalk optimize`` over the readings of
``spinewalk.studies.calibration.READINGS`` with ``--objective paper_agreement:max`` (the
command is in docs/reproduction/calibration.md). This script reads it and writes:

- the best readings with their graded Fig. 4 features, beside the ``model`` reading's;
- which unknowns matter (Optuna's PED-ANOVA importances of the agreement score);
- the paper's claims, verdict by verdict, for ``model`` and for the best reading, from
  ``spinewalk reproduce`` runs in ``--model-out`` and ``--fit-out`` (their stores resume);
- per feature, the best value any reading reached.

    .venv/bin/python bench/calibration_report.py --storage sqlite:///calibration.db \\
        --study fig4-readings --out docs/reproduction/calibration.md \\
        --model-out docs/reproduction --fit-out docs/reproduction/paper-fit
"""

from __future__ import annotations

import argparse
from pathlib import Path

import optuna

from spinewalk.studies.agreement import FEATURES, agreement_score, fig4_agreement
from spinewalk.studies.calibration import READINGS
from spinewalk.studies.reproduce import reproduce


def _trials(study):
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    return sorted(done, key=lambda t: -t.values[0])


def _measures(trial) -> dict:
    """The measures spinewalk optimize stored with the trial (its "spinewalk" user attribute)."""
    return trial.user_attrs.get("spinewalk", {}).get("measures", {})


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v).lower() if isinstance(v, bool) else str(v)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--storage", required=True)
    ap.add_argument("--study", required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--model-out", type=Path, required=True)
    ap.add_argument("--fit-out", type=Path, required=True)
    ap.add_argument("--top", type=int, default=8)
    ap.add_argument("--workers", type=int, default=None)
    args = ap.parse_args()

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.load_study(study_name=args.study, storage=args.storage)
    trials = _trials(study)
    best = trials[0]
    print(f"{len(trials)} complete trials; best {best.values[0]:.4f}: {best.params}")

    model = reproduce(args.model_out, workers=args.workers)
    fit = reproduce(args.fit_out, workers=args.workers, params=best.params,
                    command="spinewalk reproduce --preset paper-fit")
    f_model, f_fit = fig4_agreement(model.fig4), fig4_agreement(fit.fig4)

    names = list(READINGS)
    lines = [
        "# Calibration: which readings of the paper reproduce its Fig. 4-8",
        "",
        f"Made by `bench/calibration_report.py` from the study `{args.study}` "
        f"({len(trials)} complete trials, {len(study.trials)} in all).",
        "",
        "## The best readings",
        "",
        "| rank | score | " + " | ".join(f"`{n}`" for n in names) + " | "
        + " | ".join(FEATURES) + " |",
        "| --- " * (2 + len(names) + len(FEATURES)) + "|",
    ]
    for rank, t in enumerate(trials[:args.top], 1):
        m = _measures(t)
        lines.append(f"| {rank} | {t.values[0]:.3f} | "
                     + " | ".join(_fmt(t.params.get(n, "")) for n in names) + " | "
                     + " | ".join(_fmt(m.get(f"agreement_{f}", "")) for f in FEATURES) + " |")
    lines.append("| model | %.3f | " % agreement_score(f_model)
                 + " | ".join("default" for _ in names) + " | "
                 + " | ".join(_fmt(f_model[f]) for f in FEATURES) + " |")
    lines += ["", "## Which unknowns matter", ""]
    try:
        imp = optuna.importance.get_param_importances(
            study, evaluator=optuna.importance.PedAnovaImportanceEvaluator())
        lines.append("PED-ANOVA importances of the agreement score (Optuna): "
                     + ", ".join(f"`{k}` {v:.2f}" for k, v in imp.items()) + ".")
    except Exception as err:  # noqa: BLE001  (a report line, not a crash)
        lines.append(f"(no importances: {err})")
    lines += ["", "## The paper's claims: model against the best reading", "",
              "| claim | the paper | model | best reading |", "| --- | --- | --- | --- |"]
    for a, b in zip(model.claims, fit.claims):
        lines.append(f"| {a.topic} | {a.paper} | {a.verdict} | {b.verdict} |")
    n_model = sum(c.verdict == "agrees" for c in model.claims)
    n_fit = sum(c.verdict == "agrees" for c in fit.claims)
    lines += ["", f"Claims that agree: model {n_model} of {len(model.claims)}, best reading "
              f"{n_fit} of {len(fit.claims)}.", "",
              "## The best value of each feature over all readings", "",
              "| feature | best over the study | in the best reading | model |",
              "| --- | --- | --- | --- |"]
    for f in FEATURES:
        top = max((_measures(t).get(f"agreement_{f}", 0.0) or 0.0) for t in trials)
        lines.append(f"| {f} | {top:.3f} | {f_fit[f]:.3f} | {f_model[f]:.3f} |")
    args.out.write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
