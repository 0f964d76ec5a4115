"""End to end: the real server, the page in headless Chromium (Playwright), and 1,000 robots."""

from __future__ import annotations

import json
import time

import pytest

from robosquad.viewer import RunningViewer, ViewerServer
from robosquad.viewer.examples import shipped_examples
from tests.test_viewer_support import ARTIFACTS, chromium, column3, grid, write

pytestmark = pytest.mark.slow  # `make test-fast` leaves these out

SCREEN_POS = """(id) => {
  const V = window.viewer, i = V.index.get(id);
  const r = document.getElementById('view').getBoundingClientRect();
  const x = V.frame.pose[3 * i], y = V.frame.pose[3 * i + 1];
  return [r.left + r.width / 2 + (x - V.view.cx) * V.view.scale,
          r.top + r.height / 2 - (y - V.view.cy) * V.view.scale];
}"""

FPS = """(secs) => new Promise((done) => {
  const V = window.viewer, d0 = V.drawCount, f0 = V.framesReceived, t0 = performance.now();
  let n = 0;
  function tick(t) {
    n++;
    if (t - t0 < secs * 1000) requestAnimationFrame(tick);
    else done({fps: n * 1000 / (t - t0), draws: (V.drawCount - d0) * 1000 / (t - t0),
               frames: (V.framesReceived - f0) * 1000 / (t - t0), draw_ms: V.drawMs,
               frames_received: V.framesReceived - f0, drawn: V.drawCount - d0});
  }
  requestAnimationFrame(tick);
})"""


def wait_until(cond, timeout=10.0, what="condition"):
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)


def page_step(page) -> int:
    return page.evaluate("window.viewer.frame ? window.viewer.frame.step : -1")


@pytest.fixture(scope="module")
def examples():
    ex = shipped_examples()
    assert len(ex) >= 2, "the package ships example scenarios"
    return ex


def test_page_drives_the_server(tmp_path, examples):
    ARTIFACTS.mkdir(exist_ok=True)
    cli = write(tmp_path / "column.yaml", column3())
    viewer = ViewerServer(cli, examples=examples)
    # compile the engine before the page's timed waits (a cold JIT cache takes a while)
    viewer.session.advance(1)
    viewer.session.reset()
    sim = lambda: viewer.session.sim  # noqa: E731 - the current simulation (load replaces it)
    with RunningViewer(viewer) as rv, chromium() as page:
        page.goto(rv.url)
        page.wait_for_function("() => window.viewer.frame !== null && window.viewer.theme !== null")
        assert page.title() == "robosquad: column3"
        assert "paused" in page.text_content("#status")
        # the menu lists the command-line file and every shipped example, nothing else
        options = page.eval_on_selector_all("#example option", "os => os.map(o => o.value)")
        assert options == ["", *examples]

        # start, then pause: the page and the server agree on the step
        page.click("#start")
        wait_until(lambda: sim().steps_done > 10, what="the server to run")
        page.wait_for_function("() => window.viewer.frame.step > 5")
        page.click("#pause")
        wait_until(lambda: not viewer.session.running, what="pause")
        time.sleep(0.3)
        paused_at = sim().steps_done
        time.sleep(0.3)
        assert sim().steps_done == paused_at
        page.wait_for_function(f"() => window.viewer.frame.step === {paused_at}")
        assert f"step {paused_at}" in page.text_content("#status")

        # single step
        page.click("#step")
        wait_until(lambda: sim().steps_done == paused_at + 1, what="one step")
        page.wait_for_function(f"() => window.viewer.frame.step === {paused_at + 1}")

        # click robot 2, then turn avoid off for it alone
        x, y = page.evaluate(SCREEN_POS, 2)
        page.mouse.click(x, y)
        page.wait_for_function("() => window.viewer.robot && window.viewer.robot.id === 2")
        assert page.text_content("#robot-title").startswith("2")
        panel = page.text_content("#robot-panel")
        assert "pose" in panel and "formation" in panel and "1: visible" in panel
        assert page.is_checked("#rsw-avoid")
        page.click("#rsw-avoid")
        wait_until(lambda: not sim().switch("avoid")[2], what="avoid off for robot 2")
        assert sim().switch("avoid").tolist() == [True, True, False]
        page.wait_for_function(
            "() => document.getElementById('robot-panel').textContent.includes('avoid off')"
        )
        assert page.evaluate("document.getElementById('sw-avoid').indeterminate")

        # zoom: buttons and wheel
        s0 = page.evaluate("window.viewer.view.scale")
        page.click("#zoom-in")
        s1 = page.evaluate("window.viewer.view.scale")
        assert s1 == pytest.approx(s0 * 1.25)
        page.mouse.move(400, 400)
        page.mouse.wheel(0, 300)
        page.wait_for_function(f"() => window.viewer.view.scale < {s1}")
        page.click("#fit")

        # debug overlay and paths, a few steps with them, then a screenshot
        page.click("#debug")
        page.click("#show-paths")
        page.click("#start")
        page.wait_for_function(
            f"() => window.viewer.frame.step > {paused_at + 40} && window.viewer.frame.debug"
        )
        page.click("#pause")
        page.wait_for_function("() => !window.viewer.frame.running")
        page.screenshot(path=str(ARTIFACTS / "viewer-column.png"))

        # help panel and theme
        page.keyboard.press("h")
        assert page.is_visible("#help") and "Space" in page.text_content("#help")
        page.keyboard.press("Escape")
        assert not page.is_visible("#help")
        page.click("#theme")
        assert page.get_attribute("body", "data-theme") == "mono"
        page.keyboard.press("t")
        assert page.get_attribute("body", "data-theme") == "colour"

        # keyboard: space starts and pauses
        page.focus("#view")
        page.keyboard.press(" ")
        wait_until(lambda: viewer.session.running, what="space to start")
        page.keyboard.press(" ")
        wait_until(lambda: not viewer.session.running, what="space to pause")

        # load another shipped example from the menu
        other = next(n for n in examples if n != "")
        page.select_option("#example", other)
        wait_until(lambda: viewer.session.current == other, what="the example to load")
        page.wait_for_function(
            f"() => window.viewer.scene.name === {json.dumps(other)}"
            f" && window.viewer.frame.step === 0"
            f" && window.viewer.frame.n === {len(sim().robot_ids)}"
        )
        assert page.title() == f"robosquad: {sim().scenario.name}"
        assert f"{len(sim().robot_ids)} robots" in page.text_content("#status")
        page.click("#start")
        wait_until(lambda: sim().steps_done > 5, what="the example to run")
        page.click("#pause")
        page.screenshot(path=str(ARTIFACTS / "viewer-example.png"))
        assert page.errors == [], page.errors


def test_thousand_robots_in_the_page(tmp_path):
    """1,000 robots streamed to the page, plain and with the debug overlay and paths.

    This measures and reports (test-artifacts/viewer-perf.json, and printed) the page's
    frame rate (requestAnimationFrame), the frames received and drawn per second and the
    server's step and encoding times; it asserts no timing, because those depend on
    the machine's load. The frame pacing itself is checked exactly, against a fake
    clock, in tests/test_viewer_ws.py."""
    ARTIFACTS.mkdir(exist_ok=True)
    scen = write(tmp_path / "grid.yaml", grid())
    viewer = ViewerServer(scen, examples={})
    session = viewer.session
    assert len(session.sim.robot_ids) == 1000
    # the server's own cost per step, without a page: step, error metric, frame encoding
    session.advance(1)
    t0 = time.perf_counter()
    for _ in range(20):
        session.advance(1)
    step_ms = (time.perf_counter() - t0) / 20 * 1000
    t0 = time.perf_counter()
    for _ in range(20):
        frame = session.encode_frame(debug=True)
    ser_ms = (time.perf_counter() - t0) / 20 * 1000
    session.reset()
    results = {
        "robots": 1000,
        "server_step_ms": step_ms,
        "server_serialize_debug_ms": ser_ms,
        "frame_bytes_debug": len(frame),
        "frame_bytes": len(session.frame(debug=False)),
    }
    with RunningViewer(viewer) as rv, chromium() as page:
        page.goto(rv.url)
        page.wait_for_function("() => window.viewer.frame !== null && window.viewer.theme !== null")
        page.evaluate(
            "document.getElementById('speed').value = Math.log10(30);"
            "document.getElementById('speed').dispatchEvent(new Event('input'))"
        )
        wait_until(lambda: session.speed and 25 < session.speed < 40, what="speed 30")
        page.click("#start")
        page.wait_for_function("() => window.viewer.frame.step > 5")
        results["plain_30_steps_per_s"] = page.evaluate(FPS, 2.5)
        page.click("#debug")
        page.click("#show-paths")
        page.wait_for_function("() => window.viewer.frame.debug")
        results["debug_paths_30_steps_per_s"] = page.evaluate(FPS, 2.5)
        page.click("#pause")
        page.wait_for_function("() => !window.viewer.frame.running")
        assert page.evaluate("window.viewer.frame.n") == 1000
        page.screenshot(path=str(ARTIFACTS / "viewer-1000.png"))
        assert page.errors == [], page.errors
    (ARTIFACTS / "viewer-perf.json").write_text(json.dumps(results, indent=2))
    print(json.dumps(results, indent=2))
    for key in ("plain_30_steps_per_s", "debug_paths_30_steps_per_s"):
        # frames went through in both modes, however slowly the machine drew them
        assert results[key]["frames_received"] >= 1 and results[key]["drawn"] >= 1, results
