"""What every command shares: options, parameter gathering, checks of paths and numbers made
before any work, one-line errors (exit 2) and interrupts (exit 130), JSON and tables.

Only light modules are imported here (the model's parameters, typer, rich), so that
``spinewalk --help`` starts quickly; the commands import the studies and plots they need.
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import sys
import threading
import warnings
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any, NoReturn

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from ..model.params import FIELDS, SECTIONS, ParameterError, load_toml, parse_assignment
from ..model.presets import get_preset

err_console = Console(stderr=True, emoji=False, highlight=False)  # ":100:" in a grid is no emoji

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130  # 128 + SIGINT, what a shell reports for a Ctrl-C'd program

FIGURE_SUFFIXES = (".png", ".pdf", ".svg")
DATA_SUFFIXES = (".nc", ".csv")


# ---- help texts: units and defaults from the model ------------------------------------------------


def model_default(name: str) -> Any:
    """The default of a parameter as declared in model/params.py."""
    return SECTIONS[FIELDS[name]].model_fields[name].default


def param_help(name: str, what: str) -> str:
    """Help text of a flag that sets one model parameter: what it is, with the model's default."""
    return f"{what}; default {model_default(name):g} (docs/model.md)"


# ---- shared options -------------------------------------------------------------------------------

ConfigOpt = Annotated[Path | None, typer.Option(
    "--config", help="TOML file of parameters (docs/model.md names, flat or in [walker], "
                     "[spine], [actuation], [terrain], [run] tables); default: none, the model's defaults")]
PresetOpt = Annotated[str | None, typer.Option(
    "--preset", help="start from a named set of parameters (spinewalk presets lists them); "
                     "--config, --set and the flags win over it; default: model, docs/model.md's "
                     "defaults", show_default=False)]
SetOpt = Annotated[list[str] | None, typer.Option(
    "--set", help="NAME=VALUE, repeatable, e.g. --set k=200 --set cable=tension_only "
                  "(spinewalk params lists every NAME with its unit and default)")]
AlphaOpt = Annotated[float | None, typer.Option(
    "--alpha", help=param_help("alpha", "angle between the rods [deg]"))]
KappaOpt = Annotated[float | None, typer.Option(
    "--kappa", help=param_help("kappa", "d / L, where the rods cross [-]"))]
TEndOpt = Annotated[float | None, typer.Option(
    "--t-end", help=param_help("t_end", "simulated time [s]"))]
JsonOpt = Annotated[bool, typer.Option("--json", help="print one JSON object on stdout")]
PlotOpt = Annotated[Path | None, typer.Option(
    "--plot", help="write a figure (.png, .pdf or .svg); default: none")]
PeriodOpt = Annotated[int, typer.Option("--period", min=1, max=10,
                                        help="period of the cycle in front steps")]


# ---- errors and interrupts ----------------------------------------------------------------------


def say(text: str) -> None:
    """One unwrapped line on stderr (a note, never markup)."""
    err_console.print(escape(text), soft_wrap=True)


_LONG_WORD = re.compile(r"\S{121,}")


def one_line(text: str) -> str:
    """``text`` as one readable line: line breaks and other control characters escaped
    (``\\n``), and any run of more than 120 characters without a space (a 5000-digit number,
    a pasted blob) cut to its first 60: a message quoting what the user typed stays short."""
    text = "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii")
                   for c in text)
    return _LONG_WORD.sub(lambda m: f"{m.group()[:60]}...({len(m.group())} characters)", text)


def fail(message: str) -> NoReturn:
    """One line on stderr and exit code 2: the user's input cannot run."""
    err_console.print(f"[bold red]error:[/] {escape(one_line(message))}", soft_wrap=True)
    raise typer.Exit(code=EXIT_BAD_INPUT)


_SIGINT = threading.Event()  # set once Ctrl-C arrived: later errors are its consequences


def _on_sigint(signum: int, frame: Any) -> None:
    _SIGINT.set()
    # A Ctrl-C that lands inside zarr's synchronous wrapper leaves a coroutine it had created
    # but not yet scheduled; when it is collected Python warns that it "was never awaited" (two
    # lines on stderr). It is a consequence of the interrupt, not news.
    warnings.filterwarnings("ignore", message="coroutine .* was never awaited",
                            category=RuntimeWarning)
    raise KeyboardInterrupt


def _child_default_sigint() -> None:
    # A worker forked inside `interruptible` (a process pool of the analyses) dies quietly on
    # the terminal's Ctrl-C instead of printing a KeyboardInterrupt traceback of its own; the
    # command reports the interrupt.
    if signal.getsignal(signal.SIGINT) is _on_sigint:
        signal.signal(signal.SIGINT, signal.SIG_DFL)


def _quiet_after_sigint(args: threading.ExceptHookArgs) -> None:
    # After Ctrl-C a process pool's manager thread can trip over futures this process has just
    # cancelled (CPython's InvalidStateError in terminate_broken): a consequence, not news.
    if not _SIGINT.is_set():
        _THREAD_HOOK(args)


_THREAD_HOOK = threading.excepthook
_FORK_HOOK = [False]


@contextmanager
def interruptible(message: str | Callable[[], str] = "interrupted: nothing was saved") -> Iterator[None]:
    """Ctrl-C during the block prints one line (``message``, or what it returns) on stderr and
    exits with code 130, never a traceback.

    Compiled code interrupted by a signal can surface it as another error (a ``SystemError``
    from numba, a broken process pool): any error raised after a SIGINT arrived counts as the
    interrupt. Processes forked inside the block die on SIGINT without a traceback.
    """
    main = threading.current_thread() is threading.main_thread()
    previous = signal.getsignal(signal.SIGINT) if main else None
    if main:
        signal.signal(signal.SIGINT, _on_sigint)
    if not _FORK_HOOK[0]:
        os.register_at_fork(after_in_child=_child_default_sigint)
        threading.excepthook = _quiet_after_sigint
        _FORK_HOOK[0] = True
    _SIGINT.clear()
    try:
        yield
    except KeyboardInterrupt:
        _stop(message)
    except typer.Exit:
        raise
    except Exception:
        if _SIGINT.is_set():
            _stop(message)
        raise
    else:
        if _SIGINT.is_set():  # swallowed below (a study recorded it as a failed point): the
            _stop(message)    # result is not what was asked for
    finally:
        if main:
            signal.signal(signal.SIGINT, previous)


def _stop(message: str | Callable[[], str]) -> NoReturn:
    try:
        text = message() if callable(message) else message
    except Exception:  # noqa: BLE001 - the report of an interrupt must not fail itself
        text = "interrupted"
    say(text)
    raise typer.Exit(code=EXIT_INTERRUPTED) from None


# ---- the numba cache ------------------------------------------------------------------------------


def kernels_cold() -> bool:
    """Whether the run kernel must be compiled first (numba's on-disk cache has no valid entry
    for the current source): the first run then takes ~20 s before it starts."""
    from .. import _kernel as K

    try:
        return not K.simulate_kernel._cache._cache_file._load_index()
    except Exception:  # noqa: BLE001 - numba's private cache API moved: say nothing
        return False


def note_compiling() -> None:
    """Say on stderr that the kernels compile, when they will (silent when the cache is warm)."""
    if kernels_cold():
        say("compiling kernels, once (~20 s)...")


# ---- parameters ---------------------------------------------------------------------------------


def gather_params(config: Path | None, sets: list[str] | None, preset: str | None = None,
                  **named: Any) -> dict[str, Any]:
    """Parameters from --preset, then --config, then --set, then the named flags (later wins)."""
    params: dict[str, Any] = {}
    if preset is not None:
        params.update(get_preset(preset).params)
    if config is not None:
        check_input(config, "--config")
        params.update(load_toml(config))
    for text in sets or []:
        name, value = parse_assignment(text)
        params[name] = value
    params.update({k: v for k, v in named.items() if v is not None})
    return params


def check_finite(option: str, value: float) -> float:
    if not math.isfinite(value):
        raise ParameterError(f"{option} must be a finite number, got {value}")
    return value


def check_positive(option: str, value: float) -> float:
    if not (math.isfinite(value) and value > 0):
        raise ParameterError(f"{option} must be a finite number > 0, got {value}")
    return value


def check_workers(option: str, value: int | None) -> None:
    if value is not None and value < 1:
        raise ParameterError(f"{option} needs a number >= 1, got {value}")


# ---- paths, checked before any work -------------------------------------------------------------


def check_input(path: Path, option: str) -> None:
    """An input file must exist, be a file and be readable."""
    if not path.exists():
        raise ParameterError(f"{option} {path}: no such file")
    if path.is_dir():
        raise ParameterError(f"{option} {path} is a directory; give a file")
    if not os.access(path, os.R_OK):
        raise ParameterError(f"{option} {path}: cannot read it (permission denied)")


def _writable_dir(directory: Path, path: Path, option: str) -> None:
    if not directory.exists():
        raise ParameterError(f"{option} {path}: the directory '{directory}' does not exist")
    if not directory.is_dir():
        raise ParameterError(f"{option} {path}: '{directory}' is not a directory")
    if not os.access(directory, os.W_OK | os.X_OK):
        raise ParameterError(f"{option} {path}: cannot write in '{directory}' (permission denied)")


def check_output(path: Path | None, option: str, suffixes: Sequence[str] = ()) -> None:
    """An output file: a supported suffix, not a directory, in an existing writable directory."""
    if path is None:
        return
    if suffixes and path.suffix.lower() not in suffixes:
        names = ", ".join(suffixes[:-1]) + f" or {suffixes[-1]}" if len(suffixes) > 1 else suffixes[0]
        raise ParameterError(f"{option} must end in {names}, got '{path.name}'")
    if path.is_dir():
        raise ParameterError(f"{option} {path} is a directory; give a file name")
    if path.exists() and not os.access(path, os.W_OK):
        raise ParameterError(f"{option} {path}: cannot overwrite it (permission denied)")
    _writable_dir(path.parent, path, option)


def check_out_dir(out: Path, force: bool, resumes: str) -> None:
    """A study's --out directory: writable, and empty unless --force (which overwrites its files
    and resumes its ``resumes``, e.g. "sweeps")."""
    check_output_dir(out, "--out")
    if not force and out.is_dir() and any(out.iterdir()):
        raise ParameterError(f"--out {out} is not empty; give --force to overwrite its files (and "
                             f"resume its {resumes}), or another directory")


def out_dir_interrupted(out: Path, kept: str):
    """The message of a Ctrl-C into a study's --out directory: what is ``kept`` there, if anything."""

    def message() -> str:
        if out.is_dir() and any(out.iterdir()):
            return (f"interrupted: the finished {kept} are kept in {out}; rerun the same command "
                    f"with --force to resume")
        return "interrupted: nothing was saved"

    return message


def check_output_dir(path: Path, option: str) -> None:
    """An output directory: an existing writable one, or one that can be made (its nearest
    existing ancestor is a writable directory)."""
    if path.exists():
        if not path.is_dir():
            raise ParameterError(f"{option} {path} is a file; give a directory")
        if not os.access(path, os.W_OK | os.X_OK):
            raise ParameterError(f"{option} {path}: cannot write in it (permission denied)")
        return
    ancestor = path.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise ParameterError(f"{option} {path}: cannot make it, '{ancestor}' is not a directory")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise ParameterError(f"{option} {path}: cannot make it in '{ancestor}' (permission denied)")


# ---- output -------------------------------------------------------------------------------------


def json_ready(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if hasattr(value, "item"):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def print_json(obj: Any) -> None:
    sys.stdout.write(json.dumps(json_ready(obj)) + "\n")


def fmt(value: float) -> str:
    return f"{value:.10g}" if abs(value) >= 1e-3 or value == 0 else f"{value:.3e}"


# Summary fields that only a walker with extra cables defines: the table leaves them out where
# they are None (the JSON output keeps every field).
EXTRA_CABLE_FIELDS = ("extra_tension_max_N",)


def summary_table(summary: dict[str, Any], title: str) -> Table:
    # The table is at least as wide as its title, so that the title wraps only where the
    # terminal is narrower, and then between the comma-separated items.
    # A run's fields carry the units of the one summary schema (spinewalk.summary).
    from ..summary import SUMMARY_NAMES, field, format_value

    table = Table(title=title, show_header=True, header_style="bold", min_width=len(title))
    table.add_column("measure")
    table.add_column("value", justify="right")
    table.add_column("units")
    for key, value in summary.items():
        if value is None and key in EXTRA_CABLE_FIELDS:
            continue
        text = format_value(value)
        units = field(key).units if key in SUMMARY_NAMES else ""
        table.add_row(key, text, "" if units in ("", "1") else units)
    return table


def assignments(values: dict[str, Any]) -> str:
    """``alpha=140, k=800``: parameter settings without inner spaces, so they never wrap."""
    def text(v: Any) -> str:
        if isinstance(v, bool):
            return str(v).lower()
        if isinstance(v, float):
            return f"{v:g}"
        return str(v)

    return ", ".join(f"{k}={text(v)}" for k, v in values.items())
