"""``spinewalk animate``: a GIF or MP4 of one run, with the parameter options of ``simulate``.

Registered on the app by :func:`register` (``cli/__init__.py``).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from ..model.params import ParameterError, make_config
from .common import (
    AlphaOpt,
    ConfigOpt,
    KappaOpt,
    PresetOpt,
    SetOpt,
    TEndOpt,
    fail,
    gather_params,
    interruptible,
    note_compiling,
)

DEFAULT_WINDOW_S = 3.0  # without --start, the last 3 s of the run (the paper's Fig. 6 window)
RATE_TOL = 1e-9  # relative slack when comparing the sample rate with the frame rate


def needed_output_rate(t_end: float, start: float | None, stop: float | None,
                       duration: float | None, fps: float) -> float:
    """Samples per simulated second that give every frame its own sample."""
    hi = t_end if stop is None else min(stop, t_end)
    lo = max(0.0, hi - DEFAULT_WINDOW_S) if start is None else start
    window = hi - lo
    return fps * (duration / window if duration else 1.0)


def check_request(out: Path, params: dict, start: float | None, stop: float | None,
                  duration: float | None, fps: float) -> None:
    """Every check that does not need the run: output format, window, pace, sample rate."""
    from ..plots.animation import check_output

    check_output(out)
    config = make_config(**params)
    t_end = config.run.t_end
    if fps <= 0 or not math.isfinite(fps):
        raise ParameterError(f"--fps must be positive, got {fps:g}")
    if duration is not None and not (duration > 0 and math.isfinite(duration)):
        raise ParameterError(f"--duration must be positive, got {duration:g}")
    if start is not None and not 0 <= start < t_end:
        raise ParameterError(f"--start must lie in 0 <= start < t_end = {t_end:g} s, got {start:g}")
    if stop is not None and not stop > (start if start is not None else 0.0):
        raise ParameterError(f"--stop must come after --start (and after 0), got {stop:g}")
    if config.run.output_rate <= 0:
        raise ParameterError("an animation is drawn from the time series, and output_rate = 0 "
                             "keeps none: leave output_rate at its default or set it > 0")
    rate = needed_output_rate(t_end, start, stop, duration, fps)
    if config.run.output_rate < rate * (1 - RATE_TOL):
        raise ParameterError(f"{fps:g} frames per second at this pace need {rate:.6g} samples "
                             f"per simulated second, and output_rate = "
                             f"{config.run.output_rate:g}: add --set output_rate="
                             f"{math.ceil(rate * (1 - RATE_TOL))}, or lower --fps")


def animate(
    out: Annotated[Path, typer.Argument(help="the animation: .gif (Pillow) or .mp4 (needs "
                                             "ffmpeg, or pip install 'spinewalk\\[video]')")],
    alpha: AlphaOpt = None,
    kappa: KappaOpt = None,
    config: ConfigOpt = None,
    preset: PresetOpt = None,
    set_: SetOpt = None,
    t_end: TEndOpt = None,
    start: Annotated[float | None, typer.Option(
        "--start", help="first simulated time shown [s] (default: 3 s before the run ends)")] = None,
    stop: Annotated[float | None, typer.Option(
        "--stop", help="last simulated time shown [s] (default: the end of the run)")] = None,
    duration: Annotated[float | None, typer.Option(
        "--duration", help="length of the animation [s] (default: that of the window, real "
                           "time; longer is slow motion)")] = None,
    fps: Annotated[float, typer.Option("--fps", help="frames per second (a GIF stores frame "
                                                     "times in 1/100 s)")] = 20.0,
    dpi: Annotated[int, typer.Option("--dpi", min=20, max=400, help="resolution: 80 gives "
                                     "512 x 336 pixels")] = 80,
) -> None:
    """Animate one run (default: the paper's best point, 40 s; shown: its last 3 s): wheels,
    rods and the four cables coloured by tension (blue: a linear cable pushing)."""
    from ..plots.animation import animate as write_animation
    from ..plots.animation import frame_indices
    from ..simulate import simulate as run_simulation

    with interruptible("interrupted: nothing was saved"):
        try:
            params = gather_params(config, set_, preset, alpha=alpha, kappa=kappa, t_end=t_end)
            check_request(out, params, start, stop, duration, fps)
            note_compiling()
            traj = run_simulation(**params)
            frames = frame_indices(traj, DEFAULT_WINDOW_S, fps, start=start, stop=stop,
                                   duration=duration)
            write_animation(traj, out, DEFAULT_WINDOW_S, fps, dpi, start=start, stop=stop,
                            duration=duration)
        except ParameterError as err:
            fail(str(err))
    t = traj.timeseries["time"].values[frames]
    Console().print(f"animation written to {out}: {len(frames)} frames at {fps:g} fps, "
                    f"t = {t[0]:.3f}..{t[-1]:.3f} s of a run that ended {traj.outcome} at "
                    f"t = {traj.t_final:.3f} s", highlight=False)


def register(app: typer.Typer) -> None:
    app.command()(animate)
