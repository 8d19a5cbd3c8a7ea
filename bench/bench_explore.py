"""Latency of ``spinewalk explore``: from a change of the alpha slider in the browser to the
updated summary on the page, for the default design (issue 10's target: under 300 ms).

    .venv/bin/python bench/bench_explore.py --repeat 20

Serves the explorer on a free local port, opens it in Debian's headless chromium (Playwright),
waits for the first run, then presses the right / left arrow on alpha's slider handle in turn
(150 -> 150.1 -> 150 deg: one slider step, one new 40 s simulation at 200 Hz each time) and
times each press until the summary's speed cell shows that run's value (computed beforehand by
``simulate()``; the page is polled at every animation frame). Prints the median, the 90th
percentile and the worst, and the server's share (the run in its worker, the time series and the
Bokeh updates) from the Explorer's own clock.
"""

from __future__ import annotations

import argparse
import os
import shutil
import socket
import statistics
import time

# The summary pane's shadow root holds the table; the pane itself stays while its HTML changes.
_SHOWN = ("([host, text]) => { const c = host.shadowRoot && host.shadowRoot.querySelector("
          "\"td[data-key='speed_mps']\"); return c !== null && c.textContent === text; }")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=20, help="slider presses timed")
    parser.add_argument("--chromium", default=shutil.which("chromium") or "/usr/bin/chromium")
    args = parser.parse_args()

    from playwright.sync_api import sync_playwright

    import spinewalk as sw
    from spinewalk.explore import Runner, serve
    from spinewalk.summary import format_value

    speeds = {a: format_value(sw.simulate(alpha=a).summary()["speed_mps"]) for a in (150.0, 150.1)}
    runner = Runner()
    port = _free_port()
    server = serve([], port=port, show=False, threaded=True, runner=runner)
    times, server_ms = [], []
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=args.chromium, args=["--no-sandbox"])
            page = browser.new_page(viewport={"width": 1500, "height": 1100})
            time.sleep(1.0)
            page.goto(f"http://localhost:{port}/")
            page.wait_for_selector("td.sw-value[data-key=speed_mps]", timeout=120_000)
            host = page.locator(".sw-summary-pane").element_handle()
            handle = page.locator(".sw-slider-alpha .noUi-handle")
            handle.focus()
            for i in range(args.repeat + 2):  # the first two warm the path up
                key, alpha = ("ArrowRight", 150.1) if i % 2 == 0 else ("ArrowLeft", 150.0)
                t0 = time.perf_counter()
                handle.press(key)
                page.wait_for_function(_SHOWN, arg=[host, speeds[alpha]], polling="raf",
                                       timeout=30_000)
                dt = time.perf_counter() - t0
                if i >= 2:
                    times.append(dt)
                    ms = page.locator(".sw-status .sw-ok").inner_text().split(" in ")[1]
                    server_ms.append(float(ms.split(" ms")[0]))
                time.sleep(0.3)
            browser.close()
    finally:
        server.stop()
        runner.close()
    times_ms = sorted(1e3 * t for t in times)
    p90 = times_ms[min(len(times_ms) - 1, int(round(0.9 * (len(times_ms) - 1))))]
    print(f"slider change -> updated summary, default design, {len(times_ms)} presses "
          f"(nproc {os.cpu_count()}, load average {os.getloadavg()[0]:.2f}):")
    print(f"  median {statistics.median(times_ms):.0f} ms, 90th percentile {p90:.0f} ms, "
          f"worst {times_ms[-1]:.0f} ms")
    print(f"  of which the run in the worker (as the page reports it): median "
          f"{statistics.median(server_ms):.0f} ms")


if __name__ == "__main__":
    main()
