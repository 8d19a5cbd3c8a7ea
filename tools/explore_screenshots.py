"""Take the screenshots of docs/how-to/explore.md: each panel of ``spinewalk explore`` in headless
chromium.

    .venv/bin/python tools/explore_screenshots.py            # writes docs/explore_*.png
    .venv/bin/python tools/compress_images.py docs/explore_*.png

Makes a small Fig. 4-like sweep store (alpha x kappa, 20 s runs) in a temporary directory, serves
the explorer with it, and drives the page as a user would: pins the default design and types
alpha = 140 (design panel, with the comparison), types a bad value (validation message), opens the
study panel, and finds the limit cycle (gait panel; the first search in a fresh numba cache
compiles the variational kernels, minutes on 2 cores).
"""

from __future__ import annotations

import shutil
import socket
import tempfile
import time
from pathlib import Path

DOCS = Path(__file__).resolve().parents[1] / "docs"
VIEW = {"width": 1500, "height": 1050}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _type(page, name: str, text: str) -> None:
    box = page.locator(f".sw-field-{name} input")
    box.fill(text)
    box.press("Enter")


def main() -> None:
    from playwright.sync_api import expect, sync_playwright

    from spinewalk import simulate
    from spinewalk.explore import Runner, serve
    from spinewalk.studies.sweep import run_sweep
    from spinewalk.summary import format_value

    tmp = Path(tempfile.mkdtemp())
    store = tmp / "fig4_small.zarr"
    run_sweep({"alpha": "100:170:10", "kappa": "0.3:0.9:0.1"}, {"t_end": 20.0}, store=store,
              workers=1)
    runner = Runner(cycle_timeout_s=900)
    port = _free_port()
    server = serve([str(store)], port=port, show=False, threaded=True, runner=runner)
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=shutil.which("chromium"),
                                        args=["--no-sandbox"])
            page = browser.new_page(viewport=VIEW)
            time.sleep(1.0)
            page.goto(f"http://localhost:{port}/")
            page.wait_for_selector("td.sw-value[data-key=speed_mps]", timeout=120_000)
            page.locator(".sw-pin button").click()
            page.locator("table.sw-compare").wait_for()
            _type(page, "alpha", "140")
            expect(page.locator("td.sw-diff[data-key=speed_mps]")).to_have_text(
                format_value(simulate(alpha=140).summary()["speed_mps"]), timeout=30_000)
            page.locator(".sw-player button").nth(6).click()  # one frame on
            page.locator(".sw-player button").nth(6).click()
            page.locator(".bk-tab", has_text="design").scroll_into_view_if_needed()
            page.mouse.wheel(0, -5000)
            time.sleep(1.0)
            page.screenshot(path=DOCS / "explore_design.png")
            _type(page, "kappa", "1.2")
            page.locator(".sw-msg-kappa .sw-error").wait_for()
            page.locator(".sw-section-spine").scroll_into_view_if_needed()
            box = page.locator(".sw-section-spine").bounding_box()
            page.screenshot(path=DOCS / "explore_validation.png",
                            clip={"x": box["x"], "y": box["y"], "width": 700,
                                  "height": min(box["height"], 520)})
            _type(page, "kappa", "0.8")
            page.locator(".bk-tab", has_text="study").click()
            page.wait_for_function("() => Bokeh.documents[0].get_model_by_name('sw-map-measure')")
            time.sleep(1.5)
            page.screenshot(path=DOCS / "explore_study.png")
            page.locator(".bk-tab", has_text="gait").click()
            page.locator(".sw-gait-run button").click()
            page.locator("td.sw-gait").first.wait_for(timeout=900_000)
            time.sleep(1.5)
            page.screenshot(path=DOCS / "explore_gait.png")
            browser.close()
    finally:
        server.stop()
        runner.close()
        shutil.rmtree(tmp, ignore_errors=True)
    for name in ("design", "validation", "study", "gait"):
        print(DOCS / f"explore_{name}.png")


if __name__ == "__main__":
    main()
