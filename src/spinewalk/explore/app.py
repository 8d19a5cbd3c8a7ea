"""The explorer's page: the design panel (form, summary, walker, traces, compare, export), the
study panel and the gait panel, for one browser session, and :func:`serve`.

Every run goes through one :class:`~spinewalk.explore.runner.Runner` (a worker process, a time
limit), and every failure a user's input can cause (a bad value, a run too long, a store that is
not one) becomes a message on the page: a session callback never raises into the server.
"""

from __future__ import annotations

import time
from html import escape
from typing import Any

import panel as pn
from panel.io.document import unlocked

from ..model.params import Config, ParameterError, Run
from .form import PRIMARY, DesignForm
from .gait import GaitView
from .report import command_line, diff_html, summary_html, to_toml
from .rooted import RootedSweepView, RootedTrialsView
from .runner import RunFailed, Runner, RunTimeout
from .security import Root, check_token, is_local, token_auth
from .walker import FPS, TraceView, WalkerView, extra_variables, frame_samples, new_x_range, trace_views

TITLE = "spinewalk explore"


def _error_html(text: str) -> str:
    return f"<div class='sw-run-error' style='color:#b00020'>{escape(text)}</div>"


class Explorer:
    """One session's page. ``stores``: sweep stores listed in the study panel; ``root``: the
    directory under which the page may open other stores and studies (default: the current
    one)."""

    def __init__(self, runner: Runner, stores: list[str] | None = None,
                 root: Root | None = None) -> None:
        self.runner = runner
        root = root or Root(".")
        self.traj = None
        self.pinned = None
        self.samples = None
        self.last_run_s = float("nan")
        self.form = DesignForm(self.rerun, root)
        self.summary = pn.pane.HTML("", css_classes=["sw-summary-pane"], width=330)
        self.status = pn.pane.HTML("", css_classes=["sw-status"], width=520)
        self.walker = WalkerView()
        self.x_range = new_x_range()
        self.traces = trace_views(self.x_range)
        self.extra_pick = pn.widgets.Select(name="extra trace", options=[], width=200,
                                            css_classes=["sw-extra"])
        self.extra = TraceView("extra", ("kinetic_energy",), self.x_range)
        self.extra_pick.param.watch(self._pick_extra, "value")
        self.player = pn.widgets.Player(name="frame", start=0, end=1, value=0, interval=1000 // FPS,
                                        loop_policy="loop", width=520, show_loop_controls=False,
                                        css_classes=["sw-player"])
        self.player.param.watch(self._frame, "value")
        self.clock = pn.pane.HTML("", css_classes=["sw-time"])
        # compare
        self.pin = pn.widgets.Button(name="pin this design", **PRIMARY,
                                     css_classes=["sw-pin"])
        self.unpin = pn.widgets.Button(name="unpin", css_classes=["sw-unpin"])
        self.pin.on_click(self._pin)
        self.unpin.on_click(self._unpin)
        self.compare = pn.pane.HTML("<i>pin a design, then change it: the two are compared here "
                                    "and the pinned traces are drawn dotted grey</i>",
                                    css_classes=["sw-compare-pane"], width=520)
        # export
        self.toml = pn.widgets.TextAreaInput(name="design as TOML (spinewalk simulate --config)",
                                             height=260, width=520, css_classes=["sw-toml"])
        self.command = pn.widgets.TextInput(name="the same run from the command line", width=520,
                                            css_classes=["sw-command"])
        self.download = pn.widgets.FileDownload(callback=self._toml_file, filename="design.toml",
                                                label="download design.toml", width=200)
        # gait
        self.gait = GaitView()
        self.gait_button = pn.widgets.Button(name="find the limit cycle of this design",
                                             **PRIMARY, css_classes=["sw-gait-run"])
        self.gait_button.on_click(self._find_cycle)
        self.gait_period = pn.widgets.IntInput(name="period [front steps]", value=1, start=1,
                                               end=10, width=150)
        self.gait_table = pn.pane.HTML("", css_classes=["sw-gait-table"], width=400)
        # study
        self.study = RootedSweepView(list(stores or []), self._load_point, root)
        self.trials = RootedTrialsView(self._load_point, root)
        self.rerun()

    # ---- runs ------------------------------------------------------------------------------

    def rerun(self) -> None:
        """Check the form and, when it is valid, simulate and show the run."""
        # unlocked: the Bokeh models (sources, ranges) are changed directly here, and their
        # changes must reach the browser from whatever thread the server runs this callback in.
        with unlocked():
            self._rerun()

    def _rerun(self) -> None:
        try:
            config = self.form.config()
            if config is None:
                self.status.object = _error_html("not run: a parameter is invalid (see its field)")
                return
            self.run(config)
        except Exception as err:  # noqa: BLE001 - no input may take the server down
            self.status.object = _error_html(f"{type(err).__name__}: {err}")

    def run(self, config: Config) -> None:
        t0 = time.perf_counter()
        try:
            traj = self.runner.simulate(config)
        except ParameterError as err:  # found by simulate (e.g. the start state): by its field
            name = self.form.named(str(err))
            if name is not None:
                self.form.fields[name].show_error(str(err))
            self.status.object = _error_html(str(err))
            return
        except (RunTimeout, RunFailed) as err:
            self.status.object = _error_html(str(err))
            return
        self.last_run_s = time.perf_counter() - t0
        self.show(traj)

    def show(self, traj) -> None:
        self.traj = traj
        summary = traj.summary()
        self.summary.object = summary_html(summary)
        self.status.object = (f"<div class='sw-ok' style='color:#2e7d32'>simulated {traj.t_final:g} s "
                              f"in {1e3 * self.last_run_s:.0f} ms: "
                              f"{escape(summary['outcome'])} ({escape(summary['cause'])})</div>")
        self.toml.value = to_toml(traj.config)
        self.command.value = command_line(traj.config)
        t = traj.timeseries["time"].values
        self.x_range.update(start=0.0, end=float(t[-1]) if len(t) > 1 else 1.0)
        for view in self.traces:
            view.show(traj, self.pinned)
        options = extra_variables(traj)
        if self.extra_pick.value not in options:
            self.extra_pick.param.update(options=options, value=options[0] if options else None)
        else:
            self.extra_pick.options = options
        self._show_extra()
        self.samples = frame_samples(traj)
        self.walker.show_run(traj)
        if len(self.samples):
            last = len(self.samples) - 1
            frame = min(self.player.value, last)
            self.player.param.update(end=max(last, 1), value=frame)
            self._draw(frame)
        else:
            self.clock.object = "no time series to animate (output_rate = 0)"
        self._compare()

    def _show_extra(self) -> None:
        name = self.extra_pick.value
        if name and self.traj is not None:
            self.extra.names = (name,)
            self.extra.figure.title.text = f"{name} [{self.traj.timeseries[name].attrs.get('units', '')}]"
            self.extra.show(self.traj, self.pinned)

    def _pick_extra(self, event) -> None:
        with unlocked():
            self._show_extra()

    # ---- the animation ---------------------------------------------------------------------

    def _frame(self, event) -> None:
        if self.traj is not None and self.samples is not None and len(self.samples):
            with unlocked():
                self._draw(min(int(event.new), len(self.samples) - 1))

    def _draw(self, frame: int) -> None:
        sample = int(self.samples[frame])
        geo = self.walker.show_frame(sample)
        for view in (*self.traces, self.extra):
            view.move_cursor(geo["time"])
        self.clock.object = f"<span class='sw-clock'>t = {geo['time']:.2f} s</span>"

    # ---- compare ---------------------------------------------------------------------------

    def _pin(self, event=None) -> None:
        if self.traj is not None:
            self.pinned = self.traj
            with unlocked():
                self.show(self.traj)

    def _unpin(self, event=None) -> None:
        self.pinned = None
        if self.traj is not None:
            with unlocked():
                self.show(self.traj)

    def _compare(self) -> None:
        if self.pinned is None or self.traj is None:
            return
        self.compare.object = diff_html(self.pinned.summary(), self.traj.summary(),
                                        self.pinned.config.flat(), self.traj.config.flat())

    # ---- export, gait, study ---------------------------------------------------------------

    def _toml_file(self):
        from io import StringIO

        return StringIO(self.toml.value)

    def _find_cycle(self, event=None) -> None:
        config = self.form.config()
        if config is None:
            self.gait_table.object = _error_html("a parameter is invalid (see its field)")
            return
        self.gait_table.object = "<i>searching...</i>"
        try:
            cycle, one = self.runner.cycle(config, int(self.gait_period.value))
            with unlocked():
                self.gait_table.object = self.gait.show(cycle, one)
        except (ParameterError, RunTimeout, RunFailed) as err:
            with unlocked():
                self.gait.clear()
            self.gait_table.object = _error_html(str(err))
        except Exception as err:  # noqa: BLE001 - no input may take the server down
            with unlocked():
                self.gait.clear()
            self.gait_table.object = _error_html(f"{type(err).__name__}: {err}")

    def _load_point(self, params: dict[str, Any], what: str) -> None:
        params = dict(params)
        if params.get("output_rate") == 0:
            # Sweeps keep no time series; the samples come from the integrator's dense output
            # and change no step, so the point runs the same with one to animate.
            params["output_rate"] = Run().output_rate
            what += f"; output_rate {Run().output_rate:g} Hz for the animation"
        self.form.load(params, reset=True)
        self.tabs.active = 0
        self.status.object = self.status.object + f"<div class='sw-loaded'>loaded {escape(what)}</div>"

    # ---- the page --------------------------------------------------------------------------

    def page(self) -> pn.viewable.Viewable:
        design = pn.Row(
            self.form.panel(),
            pn.Column(self.status, self.walker.figure, self.player, self.clock,
                      *(v.figure for v in self.traces), self.extra_pick, self.extra.figure),
            pn.Column(pn.pane.HTML("<b>summary</b>"), self.summary,
                      pn.Row(self.pin, self.unpin), self.compare,
                      pn.pane.HTML("<b>export</b>"), self.command, self.toml, self.download))
        study = pn.Column(self.study.panel(), pn.layout.Divider(), self.trials.panel())
        gait = pn.Column(pn.Row(self.gait_button, self.gait_period), self.gait_table,
                         pn.Row(self.gait.circle, self.gait.phase))
        self.tabs = pn.Tabs(("design", design), ("study", study), ("gait", gait),
                            dynamic=False, css_classes=["sw-tabs"])
        return pn.Column(pn.pane.HTML(f"<h2 style='margin:4px'>{TITLE}</h2>"), self.tabs)


def make_app(runner: Runner, stores: list[str] | None = None, root: Root | None = None):
    """The Panel app function: a new Explorer per browser session."""
    root = root or Root(".")

    def app():
        return Explorer(runner, stores, root).page()

    return app


def url_of(host: str, port: int, token: str | None) -> str:
    """The address to open: the host (localhost for a local one) and the token as ?token=."""
    name = "localhost" if is_local(host) else f"[{host}]" if ":" in host else host
    return f"http://{name}:{port}/" + (f"?token={token}" if token else "")


def serve(stores: list[str] | None = None, port: int = 5006, host: str = "localhost",
          show: bool = True, timeout_s: float | None = None, threaded: bool = False,
          runner: Runner | None = None, token: str | None = None, root: str | None = None):
    """Serve the explorer on ``host:port``. With ``token``, every request must carry it
    (:mod:`.security`); a host other than this machine's needs one (ParameterError without).
    The page opens stores, studies and terrain files only under ``root`` (default: the current
    directory).
    With ``threaded``, returns the running server thread."""
    if token is not None:
        check_token(token)
    elif not is_local(host):
        raise ParameterError(f"--host {host} shares the explorer on a network: it needs a token "
                             f"(the default; --no-token is only for localhost)")
    rooted = Root(root or ".")
    runner = runner or Runner(**({"timeout_s": timeout_s} if timeout_s else {}))
    runner.start()
    # On localhost the page is reachable from this machine only; on a network the token, not
    # the origin, is what keeps others out (its cookie is SameSite=Strict: no other site's page
    # can open the websocket with it).
    origin = [f"localhost:{port}", f"127.0.0.1:{port}"] if is_local(host) else ["*"]
    auth = {} if token is None else {"auth_provider": token_auth(token, port)}
    if show:
        import webbrowser

        def open_tab():
            webbrowser.open_new_tab(url_of(host, port, token))
    server = pn.serve(make_app(runner, stores, rooted), port=port, address=host, show=False,
                      threaded=threaded, title=TITLE, websocket_origin=origin,
                      start=threaded, verbose=False, **auth)
    if threaded:  # (started in its thread by Panel)
        if show:
            open_tab()
        return server
    if show:
        server.io_loop.add_callback(open_tab)
    server.start()  # (what pn.serve(start=True) does, after the tab is queued)
    server.io_loop.start()
    return server
