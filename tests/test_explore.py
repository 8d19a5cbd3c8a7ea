"""``spinewalk explore`` driven in a real headless Chromium (Debian's ``chromium``, through
Playwright; the README's test command installs it): what the page shows is what ``simulate()``
and the sweep store hold for the same parameters.

One server (a worker with a 2 s time limit), one browser and one page (a session) serve the whole
module; each test starts from the default design (the page's reset button).
"""

import functools
import json
import shlex
import shutil
import socket
import time

import numpy as np
import pytest
from typer.testing import CliRunner

import spinewalk as sw
from spinewalk.cli import app
from spinewalk.model.params import load_toml, make_config
from spinewalk.summary import SUMMARY_NAMES, format_value

playwright_api = pytest.importorskip("playwright.sync_api", reason="the test extra installs it")
expect = playwright_api.expect
pytestmark = pytest.mark.browser

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
RUN_LIMIT_S = 2.0  # the server's time limit on a run in these tests
CYCLE_LIMIT_S = 900.0  # a fresh numba cache compiles the gait kernels first (minutes on 2 cores)
UPDATE_MS = 15_000  # the longest a page may take to show a new run (a loaded CI machine)
STORE_GRID = {"alpha": [130.0, 150.0], "kappa": [0.6, 0.8]}
STORE_BASE = {"t_end": 6.0}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    from spinewalk.studies.sweep import run_sweep

    path = tmp_path_factory.mktemp("explore") / "small.zarr"
    run_sweep(STORE_GRID, STORE_BASE, store=path, workers=1)
    return path


@pytest.fixture(scope="module")
def server(store):
    from spinewalk.explore import Runner, serve

    runner = Runner(timeout_s=RUN_LIMIT_S, cycle_timeout_s=CYCLE_LIMIT_S)
    port = _free_port()
    thread = serve([str(store)], port=port, show=False, threaded=True, runner=runner)
    deadline = time.time() + 60
    while time.time() < deadline:  # the server thread binds its port
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                break
        time.sleep(0.1)
    yield f"http://localhost:{port}/"
    thread.stop()
    runner.close()


@pytest.fixture(scope="module")
def browser():
    assert shutil.which(CHROMIUM), ("Debian's chromium is needed (apt-get install chromium; the "
                                    "README's test command does it)")
    with playwright_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        yield b
        b.close()


@pytest.fixture(scope="module")
def session(server, browser):
    page = browser.new_page(viewport={"width": 1500, "height": 1100})
    page.requests = []
    page.on("request", lambda r: page.requests.append(r.url))
    page.goto(server)
    page.wait_for_selector("td.sw-value[data-key=speed_mps]", timeout=60_000)
    yield page
    page.close()


@pytest.fixture
def page(session):
    """The module's page back at the default design: the design tab, the reset button (which
    loads the preset, all else at its default), the first frame."""
    session.locator(".bk-tab", has_text="design").click()
    session.locator(".sw-reset button").click()
    session.locator(".sw-player button").nth(1).click()  # first frame
    for key, text in default_summary().items():
        wait_summary(session, key, text)
    expect(session.locator(".sw-clock")).to_have_text("t = 0.00 s", timeout=UPDATE_MS)
    return session


def shown_summary(page) -> dict[str, str]:
    cells = page.locator("td.sw-value")
    return {cells.nth(i).get_attribute("data-key"): cells.nth(i).inner_text()
            for i in range(cells.count())}


def expected_summary(**params) -> dict[str, str]:
    return {k: format_value(v) for k, v in sw.simulate(**params).summary().items()}


@functools.cache
def default_summary() -> dict[str, str]:
    return expected_summary()


def wait_summary(page, key: str, text: str) -> None:
    expect(page.locator(f"td.sw-value[data-key={key}]")).to_have_text(text, timeout=UPDATE_MS)


def type_into(page, name: str, text: str) -> None:
    box = page.locator(f".sw-field-{name} input")
    box.fill(text)
    box.press("Enter")


def model_data(page, name: str) -> dict:
    return page.evaluate("(n) => { const m = Bokeh.documents[0].get_model_by_name(n);"
                         " const d = {};"
                         " const e = m.data instanceof Map ? [...m.data] : Object.entries(m.data);"
                         " for (const [k, v] of e) d[k] = "
                         "Array.from(v, x => (x.length !== undefined ? Array.from(x) : x));"
                         " return d; }", name)


def test_page_loads_the_default_from_localhost_only(page):
    """The first page shows the default design's summary exactly as ``simulate()`` prints it, and
    every file it loaded came from the local server (no CDN: the JavaScript ships inside the
    Python packages)."""
    assert shown_summary(page) == default_summary()
    page.wait_for_load_state("networkidle")
    remote = [u for u in page.requests if not u.startswith(("http://localhost:", "blob:",
                                                            "data:"))]
    assert remote == [] and len(page.requests) > 5


def test_alpha_change_updates_summary_and_animation(page):
    """Typing alpha = 140 re-simulates: the summary equals ``simulate(alpha=140)``'s to the printed
    digits, and the drawn cables and rods are that run's geometry at the frame shown (time 0, then
    one frame later after the step button), with the traces' cursor at the frame's time."""
    from spinewalk.explore.walker import frame_samples
    from spinewalk.plots.animation import walker_geometry

    expected = expected_summary(alpha=140)
    type_into(page, "alpha", "140")
    wait_summary(page, "speed_mps", expected["speed_mps"])
    assert shown_summary(page) == expected
    traj = sw.simulate(alpha=140)
    samples = frame_samples(traj)
    for frame in (0, 1):
        if frame:
            # the Player's buttons: slower, first, previous, reverse, pause, play, next, ...
            page.locator(".sw-player button").nth(6).click()
            expect(page.locator(".sw-clock")).to_have_text("t = 0.05 s", timeout=UPDATE_MS)
        geo = walker_geometry(traj, int(samples[frame]))
        cables = model_data(page, "sw-cables")
        np.testing.assert_allclose(np.array(cables["xs"]), geo["cables"][:, :, 0], atol=1e-9)
        np.testing.assert_allclose(np.array(cables["ys"]), geo["cables"][:, :, 1], atol=1e-9)
        np.testing.assert_allclose(cables["tension"], geo["tension"], atol=1e-9)
        cursor = page.evaluate("() => Bokeh.documents[0].get_model_by_name('sw-cursor-theta')"
                               ".location")
        assert cursor == pytest.approx(geo["time"])


def test_slider_change_runs_the_new_value(page):
    """A key press on alpha's slider moves it one step (0.1 deg): the field and the summary
    follow, equal to ``simulate(alpha=150.1)``."""
    expected = expected_summary(alpha=150.1)
    handle = page.locator(".sw-slider-alpha .noUi-handle")
    handle.focus()
    handle.press("ArrowRight")
    wait_summary(page, "speed_mps", expected["speed_mps"])
    assert page.locator(".sw-field-alpha input").input_value() == "150.1"
    assert shown_summary(page) == expected


def test_clicking_a_sweep_cell_loads_it(page, store):
    """A click on the cell alpha = 130, kappa = 0.6 of the store's map loads the store's base and
    that point into the form (with a time series to animate, which changes no result); the
    summary shown is ``simulate()``'s for them and agrees with the store's record of the point."""
    from spinewalk.studies.store import open_sweep

    page.locator(".bk-tab", has_text="study").click()
    page.wait_for_function("() => Bokeh.documents[0].get_model_by_name('sw-map-measure')",
                           timeout=UPDATE_MS)
    xy = page.evaluate(
        "([n, x, y]) => { const f = Bokeh.documents[0].get_model_by_name(n);"
        " const v = Bokeh.index.find_one(f); const r = v.el.getBoundingClientRect();"
        " return [r.left + v.frame.x_scale.compute(x), r.top + v.frame.y_scale.compute(y)]; }",
        ["sw-map-measure", 0.6, 130.0])
    page.mouse.click(*xy)
    expected = expected_summary(**STORE_BASE, alpha=130.0, kappa=0.6)
    wait_summary(page, "t_end_s", expected["t_end_s"])
    wait_summary(page, "speed_mps", expected["speed_mps"])
    assert shown_summary(page) == expected
    assert page.locator(".sw-field-alpha input").input_value() == "130.0"
    assert page.locator(".sw-field-kappa input").input_value() == "0.6"
    expect(page.locator(".sw-clock")).to_have_text("t = 0.00 s")  # animated (the store has no series)
    point = open_sweep(store).sel(alpha=130.0, kappa=0.6)
    assert format_value(float(point["speed_mps"])) == expected["speed_mps"]


def test_bad_values_show_their_message_next_to_the_field(page):
    """Out-of-range, non-numeric and shape-breaking values each get the model's message next to
    their own field, nothing is run, and the next good value runs again (the server lives)."""
    before = shown_summary(page)
    type_into(page, "alpha", "190")
    msg = page.locator(".sw-msg-alpha .sw-error")
    msg.wait_for(timeout=UPDATE_MS)
    assert "less than 180" in msg.inner_text() and "(0, 180)" in msg.inner_text()
    type_into(page, "alpha", "abc")
    expect(page.locator(".sw-msg-alpha .sw-error")).to_contain_text("valid number",
                                                                    timeout=UPDATE_MS)
    type_into(page, "alpha", "150")
    type_into(page, "a", "1.3")
    page.locator(".sw-msg-a .sw-error").wait_for(timeout=UPDATE_MS)
    assert "kappa L" in page.locator(".sw-msg-a .sw-error").inner_text()
    assert page.locator(".sw-msg-alpha .sw-error").count() == 0
    assert shown_summary(page) == before
    type_into(page, "a", "0")
    expected = expected_summary(k=400)
    type_into(page, "k", "400")
    wait_summary(page, "speed_mps", expected["speed_mps"])


def test_export_is_the_same_run(page, tmp_path):
    """The exported TOML read back is the design's Config, and the exported command line, run,
    prints the summary the page shows."""
    type_into(page, "k", "300")
    expected = expected_summary(k=300)
    wait_summary(page, "speed_mps", expected["speed_mps"])
    toml = page.locator(".sw-toml textarea").input_value()
    command = page.locator(".sw-command input").input_value()
    path = tmp_path / "design.toml"
    path.write_text(toml)
    assert make_config(**load_toml(path)) == make_config(k=300)
    args = shlex.split(command)
    assert args[:2] == ["spinewalk", "simulate"]
    result = CliRunner().invoke(app, [*args[1:], "--json"])
    assert result.exit_code == 0, result.output
    got = json.loads(result.stdout)
    assert {k: format_value(got[k]) for k in SUMMARY_NAMES} == shown_summary(page)


def test_pinned_design_is_compared(page):
    """After pinning the default and changing k, the comparison lists k's two values and both
    summaries, the current one equal to ``simulate(k=800)``'s."""
    page.locator(".sw-pin button").click()
    page.locator("table.sw-compare").wait_for(timeout=UPDATE_MS)
    expected = expected_summary(k=800)
    type_into(page, "k", "800")
    wait_summary(page, "speed_mps", expected["speed_mps"])
    table = page.locator("table.sw-compare")
    expect(page.locator("td.sw-diff[data-key=speed_mps]")).to_have_text(expected["speed_mps"],
                                                                         timeout=UPDATE_MS)
    assert "800" in table.inner_text() and "500" in table.inner_text()
    assert default_summary()["speed_mps"] in table.inner_text()
    page.locator(".sw-unpin button").click()


def test_gait_panel_shows_the_limit_cycle_of_the_design(page):
    """The gait panel's search gives the limit cycle ``limit_cycle()`` finds for the design: the
    same stability and spectral radius to the printed digits, and the multipliers plotted on the
    unit-circle figure are its multipliers."""
    from spinewalk.analysis.gait import limit_cycle

    page.locator(".bk-tab", has_text="gait").click()
    page.locator(".sw-gait-run button").click()
    radius = page.locator("td.sw-gait[data-key='spectral radius']")
    radius.wait_for(timeout=1000 * CYCLE_LIMIT_S)
    cycle = limit_cycle()
    assert radius.inner_text() == format_value(cycle.spectral_radius)
    assert page.locator("td.sw-gait[data-key='stable']").inner_text() == (
        "yes" if cycle.stable else "no")
    mu = model_data(page, "sw-multipliers")
    shown = np.sort_complex(np.array(mu["re"]) + 1j * np.array(mu["im"]))
    np.testing.assert_allclose(shown, np.sort_complex(cycle.multipliers), atol=1e-6)


def test_a_run_too_long_is_cut_off_with_a_message(page):
    """A run longer than the server's limit (1e5 s, no time series) is cut off with a message
    naming the limit, and the next run works (the worker was restarted)."""
    if not page.locator(".sw-field-output_rate input").is_visible():
        page.locator(".sw-section-run .card-header").first.click()  # the run section starts folded
    type_into(page, "output_rate", "0")
    type_into(page, "t_end", "100000")
    err = page.locator(".sw-status .sw-run-error")
    err.wait_for(timeout=UPDATE_MS + 1000 * RUN_LIMIT_S)
    assert "cut off" in err.inner_text() and f"limit {RUN_LIMIT_S:g} s" in err.inner_text()
    type_into(page, "t_end", "40")
    type_into(page, "output_rate", "200")
    expected = expected_summary()
    page.locator(".sw-status .sw-ok").wait_for(timeout=60_000)
    wait_summary(page, "speed_mps", expected["speed_mps"])
    assert shown_summary(page) == expected


def test_the_command_line_loads_no_web_stack_and_refuses_a_bad_store(tmp_path):
    """``spinewalk --help`` imports neither panel nor bokeh (they load inside the command), and
    ``spinewalk explore`` given a path that is not a sweep store exits with code 2 and one line,
    before it serves anything."""
    import subprocess
    import sys

    code = ("import sys; from spinewalk.cli import app; print(sorted(m for m in ('panel', 'bokeh')"
            " if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
    result = CliRunner().invoke(app, ["explore", str(tmp_path), "--no-browser"])
    assert result.exit_code == 2
    assert "not a spinewalk sweep store" in result.output
    assert len(result.output.strip().splitlines()) == 1
