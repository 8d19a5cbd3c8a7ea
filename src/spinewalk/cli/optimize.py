"""``spinewalk optimize`` and ``spinewalk study report``: design search on Optuna
(spinewalk.search; docs/optimize.md). Optuna loads inside the commands, never at import."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from ..model.params import ParameterError
from ..model.presets import get_preset
from .common import (
    ConfigOpt,
    JsonOpt,
    PresetOpt,
    SetOpt,
    check_input,
    check_output_dir,
    check_workers,
    err_console,
    fail,
    gather_params,
    interruptible,
    note_compiling,
    one_line,
    print_json,
    say,
)
from .studies import DaskLocalOpt, SchedulerOpt, WorkersOpt

DEFAULT_STORAGE = "sqlite:///study.db"

StorageOpt = Annotated[str, typer.Option(
    "--storage", help="where the study lives: sqlite:///FILE.db (embedded, the default), any "
                      "SQLAlchemy URL (postgresql://..., mysql+pymysql://...) or journal:FILE.log "
                      "(Optuna's journal file) or memory (nothing kept); an existing study is continued")]
StudyOpt = Annotated[str, typer.Option("--study", help="the study's name in the storage")]


def _storage(url: str) -> str | None:
    return None if url == "memory" else url


def storage_failures() -> tuple[type[BaseException], ...]:
    """The errors of a storage that stopped taking writes (Optuna wraps SQLAlchemy's)."""
    from optuna.exceptions import StorageInternalError
    from sqlalchemy.exc import SQLAlchemyError

    return OSError, StorageInternalError, SQLAlchemyError


def _storage_failed(err: BaseException, storage: str) -> str:
    """The line for a study whose storage failed: the first line of the deepest cause."""
    while err.__cause__ is not None:
        err = err.__cause__
    text = (str(err).strip().splitlines() or [type(err).__name__])[0]
    return (f"cannot write the study in {storage}: {text}; its complete trials are kept: free "
            f"space and rerun the same command to continue")


def _interrupted(storage: str, study: str) -> str:
    return (f"interrupted: completed trials are kept in study '{study}' of {storage} (the "
            f"trials in flight are queued again); rerun the same command to continue")


ParamOpt = Annotated[list[str] | None, typer.Option(
    "--param", help="a searched parameter (docs/model.md names): NAME=LO:HI (float), "
                    "NAME=LO:HI:log, NAME=LO:HI:int or NAME=v1,v2,... (choice); repeatable; "
                    "fractions allowed, e.g. --param kappa=1/15:14/15")]
ObjectiveOpt = Annotated[list[str] | None, typer.Option(
    "--objective", help="NAME:max or NAME:min, NAME a summary field (speed_mps, "
                        "step_period_s, distance_m, ...) or spectral_radius, min_slope, "
                        "robustness, mfpt, sigma_mfpt, gsn (rough ground: mfpt needs a "
                        "terrain_sigma); "
                        "several: a multi-objective study (NSGA-II) and its Pareto front; "
                        "default speed_mps:max")]
ConstraintOpt = Annotated[list[str] | None, typer.Option(
    "--constraint", help="walking, no_lift_off, stable, or NAME<=X / NAME>=X; repeatable")]
SpaceOpt = Annotated[Path | None, typer.Option(
    "--space", help="TOML file with a [param] table (NAME = \"LO:HI\" or a list of choices),"
                    " an [optimize] table (objective, constraint) and any parameters "
                    "beside them")]
TrialsOpt = Annotated[int, typer.Option(
    "--trials", help="complete trials the study should hold; a rerun continues up to it")]
SamplerOpt = Annotated[str | None, typer.Option(
    "--sampler", help="tpe (default for one objective), cmaes, nsga2 (default for "
                      "several), random or grid (10 values per float range)")]
SeedOpt = Annotated[int | None, typer.Option(
    "--seed", help="seed of the sampler: a new study with --workers 1 is reproducible; "
                   "default: none")]
StaleAfterOpt = Annotated[int, typer.Option(
    "--stale-after", help="seconds without a heartbeat after which a RUNNING trial counts "
                          "as a dead process's: failed and queued again")]
ReportOpt = Annotated[Path | None, typer.Option(
    "--report", help="when finished, write the study's report (tables, figures, the best "
                     "design re-simulated, its GIF) into this directory; default: none")]
NoProgressOpt = Annotated[bool, typer.Option("--no-progress", help="no progress bar")]


def optimize(
    param: ParamOpt = None,
    objective: ObjectiveOpt = None,
    constraint: ConstraintOpt = None,
    space: SpaceOpt = None,
    config: ConfigOpt = None,
    preset: PresetOpt = None,
    set_: SetOpt = None,
    trials: TrialsOpt = 100,
    sampler: SamplerOpt = None,
    seed: SeedOpt = None,
    storage: StorageOpt = DEFAULT_STORAGE,
    study: StudyOpt = "spinewalk",
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
    dask_local: DaskLocalOpt = None,
    stale_after: StaleAfterOpt = 60,
    report: ReportOpt = None,
    no_progress: NoProgressOpt = False,
    as_json: JsonOpt = False,
) -> None:
    """Search designs with Optuna: any parameters, any summary field or derived measure as
    objective(s), constraints; a resumable study in SQLite, any SQL database or a journal file,
    trials on local processes or Dask."""
    from ..search.study import optimize as run_optimize

    with interruptible(lambda: _interrupted(storage, study)):
        try:
            check_workers("--workers", workers)
            if report is not None:
                check_output_dir(report, "--report")
            searched, objectives, constraints, base = _search_request(
                param, objective, constraint, space, config, preset, set_)
            progress = _progress(not no_progress and not as_json)
            note_compiling()
            with progress as on_trial:
                result = run_optimize(
                    searched, objectives, constraints=constraints, base=base, n_trials=trials,
                    sampler=sampler, seed=seed, storage=_storage(storage), study_name=study,
                    workers=workers, scheduler=scheduler, dask_local=dask_local,
                    stale_after_s=stale_after, on_trial=on_trial)
            files = _write_report(result, report)
        except ParameterError as err:
            fail(str(err))
        except storage_failures() as err:  # a full disk, a file-size limit, a lost database
            err_console.print(f"[bold red]error:[/] {escape(one_line(_storage_failed(err, storage)))}",
                              soft_wrap=True)
            raise typer.Exit(code=1) from None
    _show_result(result, files if report is not None else None, as_json)


def _search_request(param: list[str] | None, objective: list[str] | None,
                    constraint: list[str] | None, space: Path | None, config: Path | None,
                    preset: str | None, set_: list[str] | None):
    """(searched dimensions or None to continue the recorded study, objectives, constraints,
    fixed parameters) from the flags and the --space file: --param over the file's [param],
    --objective / --constraint over its [optimize], --config and --set over the file's
    parameters, which are over --preset's."""
    from ..search.space import load_search_toml, make_dimension, parse_param

    searched = [parse_param(text) for text in param or []]
    objectives = list(objective or [])
    constraints = list(constraint or [])
    base: dict[str, Any] = {}
    if space is not None:
        check_input(space, "--space")
        table, objs, cons, base = load_search_toml(space)
        given = {d.name for d in searched}  # --param overrides the file's
        searched = [make_dimension(k, v) for k, v in table.items() if k not in given] + searched
        objectives = objectives or objs
        constraints = constraints or cons
    if preset is not None:  # under the --space file's parameters, --config and --set
        base = {**get_preset(preset).params, **base}
    base.update(gather_params(config, set_))
    fresh = bool(searched)
    if not fresh and (objectives or constraints or base):
        raise ParameterError("--objective, --constraint, --preset and --set/--config need "
                             "--param "
                             "(alone, --storage and --study continue a recorded study)")
    return (searched if fresh else None, objectives or ["speed_mps:max"], constraints, base)


def _write_report(result, report: Path | None) -> list[Path]:
    """The study's report written into ``report`` (none: nothing written); its files."""
    if report is None:
        return []
    from ..search.report import write_report

    return write_report(result.study, result.search, report).files


def _show_result(result, report_files: list[Path] | None, as_json: bool) -> None:
    """The result as one JSON object (with the report's files when one was asked for), or as
    the table, the best designs and the files written."""
    if as_json:
        out = result.to_dict()
        if report_files is not None:
            out["report"] = [str(p) for p in report_files]
        print_json(out)
        return
    _print_result(result.to_dict(), report_files or [])


class _progress:
    """A rich progress bar of complete trials on stderr (a no-op when off or not a terminal)."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.bar = None

    def __enter__(self):
        console = Console(stderr=True)
        if not self.enabled or not console.is_terminal:
            return None
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

        self.bar = Progress("[bold]optimize", BarColumn(), MofNCompleteColumn(), "trials",
                            TimeElapsedColumn(), console=console)
        self.bar.__enter__()
        task = self.bar.add_task("optimize", total=None)

        def update(done: int, total: int, result: dict) -> None:
            self.bar.update(task, completed=done, total=total)

        return update

    def __exit__(self, *exc):
        if self.bar is not None:
            self.bar.__exit__(*exc)
        return False


def _print_result(report: dict[str, Any], files: list[Path]) -> None:
    console = Console()
    table = Table(title=f"spinewalk optimize: study '{report['study']}' ({report['storage']})",
                  header_style="bold")
    table.add_column("measure")
    table.add_column("value", justify="right")
    rows = [("objectives", ", ".join(report["objectives"])),
            ("search space", ", ".join(report["space"])),
            ("constraints", ", ".join(report["constraints"]) or "none"),
            ("sampler", report["sampler"]), ("complete trials", report["n_trials"]),
            ("feasible trials", report["n_feasible"]), ("completed now", report["n_new"]),
            ("failed (errors, dead processes)", report["n_failed"]),
            ("executor", report["executor"]), ("wall time", f"{report['wall_time_s']:.2f} s")]
    for key, value in rows:
        table.add_row(key, str(value))
    console.print(table)
    if not report["best"]:
        say("no feasible design yet")
    for entry in report["best"][:20]:
        values = ", ".join(f"{o.partition(':')[0]} = {v:.6g}"
                           for o, v in zip(report["objectives"], entry["values"]))
        where = ", ".join(f"{k} = {v:.6g}" if isinstance(v, float) else f"{k} = {v}"
                          for k, v in entry["params"].items())
        console.print(f"best (trial {entry['number']}): {values} at {where}")
    for path in files:
        console.print(f"written: {path}")


study_app = typer.Typer(no_args_is_help=True, rich_markup_mode=None,
                        help="Work with a recorded optimisation study.")


@study_app.command("report")
def study_report(
    out: Annotated[Path, typer.Option("--out", help="directory of the report")] = Path(
        "study-report"),
    storage: StorageOpt = DEFAULT_STORAGE,
    study: StudyOpt = "spinewalk",
    as_json: JsonOpt = False,
) -> None:
    """The report of a study: best trials, optimisation history, Pareto front, importances,
    slices, and the best design re-simulated from scratch with its figure, limit cycle and GIF."""
    from ..search.report import write_report
    from ..search.storage import open_storage
    from ..search.study import open_recorded

    with interruptible():
        try:
            check_output_dir(out, "--out")
            optuna_study, search = open_recorded(open_storage(_storage(storage)), study)
            note_compiling()
            result = write_report(optuna_study, search, out)
        except ParameterError as err:
            fail(str(err))
    if as_json:
        print_json(result.to_dict())
        return
    console = Console()
    console.print(f"report written to {result.markdown}")
    for path in result.files:
        console.print(f"  {path}")


def register(app: typer.Typer) -> None:
    app.command(short_help="Search designs with Optuna (resumable, parallel, "
                           "multi-objective).")(optimize)
    app.add_typer(study_app, name="study")
