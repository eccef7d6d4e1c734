"""Replay pages: size, load time and playback rate in headless Chromium.

For each run folder (``troopers run ... --out DIR``) or built-in scenario (``paper-fig3``: run
here into a temporary folder), the page is built as ``troopers replay`` builds it
(:func:`troopers.viz.replay_page.replay_page_for_run`, which re-simulates the run), then opened
in headless Chromium (Playwright, Debian's ``chromium``) several times:

* size: bytes of ``replay.html``;
* load: from the start of the navigation to ``window.replay.ready`` (``replay.loadMs``, the
  page's own clock: parsing, decoding, the first drawing), the median of ``--loads`` loads;
* playback: with the speed "every frame" (one new frame per display frame) the page plays from
  frame 0 for ``--seconds`` seconds while a ``requestAnimationFrame`` loop in the page records the
  frame shown at each display frame; fps = new frames shown per second; with the display
  frame rate (rAF callbacks per second) and the time one drawing takes (``replay.lastDrawMs``,
  median and 95th percentile);
* seek: the time of 20 random ``replay.seek(i)`` calls (median and maximum).

Usage::

    python benchmarks/bench_replay_page.py paper-fig2 paper-fig3 paper-fig4 paper-fig6 /tmp/store50
    python benchmarks/bench_replay_page.py /tmp/store50 --page /tmp/store50/replay.html   # page already built

Targets (issue 15): the paper's scenes under 1 MB; the 50-robot store mission under 25 MB,
open in under 3 s, play at 30 frames per second.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

PLAY_JS = """async (seconds) => {
  const r = window.replay;
  r.pause(); r.seek(0); r.speed = 0;
  const shown = [], draw = [];
  let stop = false;
  const t0 = performance.now();
  const loop = (now) => { shown.push([now, r.frame]); draw.push(r.lastDrawMs); if (!stop) requestAnimationFrame(loop); };
  requestAnimationFrame(loop);
  r.play();
  await new Promise((ok) => {
    const check = () => { if (performance.now() - t0 >= seconds * 1000 || r.frame >= r.frames - 1) ok(); else setTimeout(check, 50); };
    check();
  });
  stop = true; r.pause();
  return {shown, draw, frames: r.frames};
}"""

SEEK_JS = """() => {
  const r = window.replay, out = [];
  let x = 12345;
  for (let k = 0; k < 20; k++) {
    x = (x * 1103515245 + 12345) % 2147483648;
    const i = x % r.frames, t = performance.now();
    r.seek(i);
    out.push(performance.now() - t);
  }
  return out;
}"""


def build(target: str, work: Path) -> tuple[Path, float]:
    """The page of ``target`` (a run folder or a built-in scenario) and the seconds it took."""
    from troopers.scenario import build_simulation, builtin_scenarios, load_scenario
    from troopers.viz.replay_page import replay_page_for_run

    run_dir = Path(target)
    if not run_dir.is_dir():
        scenario = load_scenario(builtin_scenarios()[target])
        run_dir = build_simulation(scenario).run(seed=scenario.seed).save(work / target)
    t = time.perf_counter()
    page = replay_page_for_run(run_dir, work / f"{run_dir.name}.html")
    return page, time.perf_counter() - t


def measure(browser, page: Path, loads: int, seconds: float) -> dict:
    times, play, seeks = [], None, None
    for k in range(loads):
        tab = browser.new_page(viewport={"width": 1280, "height": 800})
        errors: list[str] = []
        tab.on("pageerror", lambda e: errors.append(str(e)))
        tab.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        tab.goto(page.resolve().as_uri())
        for _ in range(6000):
            if tab.evaluate("(window.replay && window.replay.ready) || window.replayError || false"):
                break
            tab.wait_for_timeout(10)
        if errors or tab.evaluate("window.replayError || ''"):
            raise SystemExit(f"{page}: {errors or tab.evaluate('window.replayError')}")
        times.append(tab.evaluate("replay.loadMs") / 1000)
        if k == loads - 1:
            seeks = tab.evaluate(SEEK_JS)
            play = tab.evaluate(PLAY_JS, seconds)
        tab.close()
    shown = play["shown"]
    span = (shown[-1][0] - shown[0][0]) / 1000 if len(shown) > 1 else float("nan")
    advanced = shown[-1][1] - shown[0][1]
    draws = sorted(d for d in play["draw"][1:] if d)
    return {
        "size_bytes": page.stat().st_size,
        "load_s": statistics.median(times), "load_s_all": [round(t, 3) for t in times],
        "frames": play["frames"],
        "fps": advanced / span if span > 0 else float("nan"),
        "display_fps": (len(shown) - 1) / span if span > 0 else float("nan"),
        "draw_ms_median": statistics.median(draws) if draws else float("nan"),
        "draw_ms_p95": draws[int(0.95 * (len(draws) - 1))] if draws else float("nan"),
        "seek_ms_median": statistics.median(seeks), "seek_ms_max": max(seeks),
        "played_s": span, "frames_played": advanced,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("targets", nargs="+", help="run folders or built-in scenario names")
    ap.add_argument("--page", action="append", default=[], help="a page already built, for the target at the same place")
    ap.add_argument("--loads", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=6.0, help="playback measured for this long (or to the end)")
    ap.add_argument("--json", type=Path, help="write the numbers here too")
    args = ap.parse_args(argv)

    from playwright.sync_api import sync_playwright

    rows = []
    with tempfile.TemporaryDirectory() as tmp, sync_playwright() as pw:
        exe = shutil.which("chromium") or shutil.which("chromium-browser")
        browser = pw.chromium.launch(executable_path=exe, args=["--no-sandbox"]) if exe else pw.chromium.launch()
        for k, target in enumerate(args.targets):
            if k < len(args.page):
                page, built = Path(args.page[k]), float("nan")
            else:
                page, built = build(target, Path(tmp))
            row = {"target": target, "build_s": built, **measure(browser, page, args.loads, args.seconds)}
            rows.append(row)
            print(f"{target}: {row['size_bytes'] / 1e6:.3f} MB, build {built:.1f} s, load {row['load_s']:.2f} s "
                  f"(all {row['load_s_all']}), {row['frames']} frames, {row['fps']:.1f} fps "
                  f"(display {row['display_fps']:.1f}/s, draw {row['draw_ms_median']:.1f} ms median, "
                  f"{row['draw_ms_p95']:.1f} ms p95), seek {row['seek_ms_median']:.1f} ms median, "
                  f"{row['seek_ms_max']:.1f} ms max", flush=True)
        browser.close()
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
