"""The replay page in a real headless Chromium (Playwright, Debian's ``chromium``): it loads with
no console errors and no request off the page, seeking changes what is drawn and shows the run's
coverage at that frame's time, the map's frontier is the one the project computes, every layer
toggle hides its layer and brings it back, hovering a robot names it, and a screenshot is not
blank. The tests skip, saying why, only when no browser can be launched.

``TROOPERS_UPDATE_SCREENSHOT=1 python -m pytest tests/test_replay_page.py`` also writes the
screenshot of the paper's fig. 3 scene to ``docs/replay.png`` (the README's picture).
"""

from __future__ import annotations

import base64
import io
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from troopers import Scenario
from troopers.belief import frontier_mask
from troopers.scenario import build_simulation, builtin_scenarios, load_scenario
from troopers.snapshots import replay_run
from troopers.viz.animate import radio_links, view_window
from troopers.viz.replay_page import replay_page_for_run, write_replay_page

pytestmark = pytest.mark.slow  # the fast tier (pytest -m "not slow") leaves these out: CONTRIBUTING.md

DOCS = Path(__file__).resolve().parents[1] / "docs"
LAYERS = ("truth", "explored", "frontier", "sensors", "trajectories", "links", "paths")
FRAMES = 60


@pytest.fixture(scope="module")
def browser():
    sync_api = pytest.importorskip("playwright.sync_api", reason="Playwright is not installed (the test extra)")
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    try:
        pw = sync_api.sync_playwright().start()
    except Exception as exc:  # pragma: no cover - depends on the machine
        pytest.skip(f"Playwright cannot start: {exc}")
    try:
        b = pw.chromium.launch(executable_path=exe, args=["--no-sandbox"]) if exe else pw.chromium.launch()
    except Exception as exc:  # pragma: no cover - depends on the machine
        pw.stop()
        pytest.skip(f"no headless Chromium can be launched (chromium on PATH: {exe or 'none'}): "
                    f"{str(exc).splitlines()[0]}")
    yield b
    b.close()
    pw.stop()


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A run folder of a short mission with a limited radio range and a lost robot, its replay
    (result, snapshots) and its page."""
    out = tmp_path_factory.mktemp("run")
    scenario = Scenario(map="paper-fig3", robots=4, t_max=30.0, sensor_range=2.0, comm_range=6.0,
                        losses=((3, 12.0),))
    build_simulation(scenario).run(seed=scenario.seed).save(out)
    result, snaps = replay_run(out, max_frames=FRAMES)
    page = replay_page_for_run(out, out / "replay.html", max_frames=FRAMES)
    return result, snaps, page


class Page:
    """A loaded replay page and what it logged."""

    def __init__(self, browser, path: Path, size=(1200, 760)) -> None:
        self.page = browser.new_page(viewport={"width": size[0], "height": size[1]})
        self.errors: list[str] = []
        self.requests: list[str] = []
        self.page.on("console", lambda m: self.errors.append(f"{m.type}: {m.text}") if m.type == "error" else None)
        self.page.on("pageerror", lambda e: self.errors.append(f"page error: {e}"))
        self.page.on("request", lambda r: self.requests.append(r.url))
        self.page.goto(path.resolve().as_uri())
        self.wait_for("(window.replay && window.replay.ready) || window.replayError")
        assert not self.page.evaluate("window.replayError || ''")

    def wait_for(self, expression: str, limit_s: float = 120.0) -> None:
        """Poll ``expression`` until it is true (the page's policy forbids ``wait_for_function``'s eval)."""
        for _ in range(int(limit_s / 0.02)):
            if self.page.evaluate(expression):
                return
            self.page.wait_for_timeout(20)
        pytest.fail(f"the page never got {expression}")

    def js(self, expression: str, arg=None):
        return self.page.evaluate(expression, arg)

    def pixels(self) -> np.ndarray:
        """The map canvas as an RGBA array."""
        from PIL import Image

        url = self.js("document.getElementById('map').toDataURL('image/png')")
        return np.asarray(Image.open(io.BytesIO(base64.b64decode(url.split(",", 1)[1]))).convert("RGBA"))

    def close(self) -> None:
        self.page.close()


@pytest.fixture(scope="module")
def page(browser, run):
    p = Page(browser, run[2])
    yield p
    p.close()


def beliefs(snaps) -> list[np.ndarray]:
    return [k.copy() for k in snaps.beliefs()]


def test_page_loads_with_no_console_errors_and_no_network(page, run):
    result, snaps, path = run
    assert page.errors == []
    assert all(u.startswith(("file:", "data:", "blob:")) for u in page.requests), page.requests
    text = path.read_text(encoding="utf-8")
    assert "http://" not in text and "https://" not in text
    assert page.js("replay.frames") == len(snaps)
    assert page.js("replay.meta.robots") == 4 and page.js("replay.meta.comm_range") == 6.0


def test_seeking_changes_the_drawing_and_shows_the_runs_coverage(page, run):
    result, snaps, _ = run
    known = beliefs(snaps)
    r0, r1, c0, c1 = view_window(result)
    drawn = []
    for f in (0, len(snaps) // 3, len(snaps) // 2, len(snaps) - 1):
        assert page.js("i => replay.seek(i)", f) == f
        assert page.js("replay.frame") == f
        step = snaps.steps[f]
        assert page.js("replay.simStep()") == step
        assert page.js("replay.explored()") == result.explored[step]  # float64 carried exactly
        assert page.js("replay.time()") == result.t[step]
        shown = page.page.inner_text("#explored")
        assert shown.startswith(f"{100 * result.explored[step]:.1f} %"), shown
        # the page's own frontier and known cells are the project's (the window holds them all)
        assert page.js("replay.knownCells()") == int((known[f] >= 0).sum())
        assert page.js("replay.frontierCells()") == int(frontier_mask(known[f])[r0:r1, c0:c1].sum())
        assert int(frontier_mask(known[f]).sum()) == int(frontier_mask(known[f])[r0:r1, c0:c1].sum())
        drawn.append(page.pixels())
    for a, b in zip(drawn, drawn[1:]):
        assert (a != b).any(axis=-1).sum() > 100
    # back again by deltas: the same picture as the first time
    page.js("replay.seek(0)")
    assert (page.pixels() == drawn[0]).all()
    page.js("replay.step(5)")
    page.js("replay.step(-5)")
    assert (page.pixels() == drawn[0]).all()


def _frame_for(layer: str, result, snaps) -> int:
    """A frame at which ``layer`` has something to draw."""
    known = beliefs(snaps)
    occupied = result.grid.occupied
    for f in range(len(snaps) // 2, 0, -1):
        step = snaps.steps[f]
        xy, teams = result.trajectories[step], result.teams[step]
        ok = {
            "truth": ((known[f] < 0) & occupied).any(),
            "explored": (known[f] >= 0).any(),
            "frontier": frontier_mask(known[f]).any(),
            "sensors": True,
            "trajectories": True,
            "links": len(radio_links(xy, teams, 6.0)) > 0,
            "paths": bool(snaps.paths[f]),
        }[layer]
        if ok:
            return f
    pytest.fail(f"no frame has anything for the layer {layer}")


@pytest.mark.parametrize("layer", LAYERS)
def test_a_toggle_hides_its_layer_and_brings_it_back(page, run, layer):
    result, snaps, _ = run
    page.js("i => replay.seek(i)", _frame_for(layer, result, snaps))
    assert page.js("replay.layers")[layer] is True
    before = page.pixels()
    assert page.js("n => replay.toggle(n)", layer) is False
    assert page.js("replay.layers")[layer] is False
    hidden = page.pixels()
    assert (hidden != before).any(axis=-1).sum() > 10
    assert page.page.is_checked(f"#layers label:nth-child({LAYERS.index(layer) + 1}) input") is False
    assert page.js("n => replay.toggle(n, true)", layer) is True
    assert (page.pixels() == before).all()


def test_hover_names_a_robot_and_a_robot_can_be_followed(page, run):
    result, snaps, _ = run
    f = len(snaps) - 1
    page.js("i => replay.seek(i)", f)
    step = snaps.steps[f]
    for i in range(4):
        robot = page.js("i => replay.robot(i)", i)
        lost = result.teams[step, i] < 0
        role = "lost" if lost else ("leader" if result.roles[step, i] == 1 else "trooper")
        assert robot["role"] == role
        assert robot["team"] == (None if lost else int(result.teams[step, i]))
        assert abs(robot["x"] - result.trajectories[step, i, 0]) <= 0.006
    assert page.js("replay.robot(3).role") == "lost"  # lost at 12 s
    box = page.page.locator("#map").bounding_box()
    at = page.js("replay.screen(0)")
    page.page.mouse.move(box["x"] + at["x"], box["y"] + at["y"])
    tip = page.page.inner_text("#tip")
    assert tip.startswith("robot 0 · " + page.js("replay.robot(0).role")) and "sub-team" in tip
    page.page.mouse.move(box["x"] + 1, box["y"] + 1)
    whole = page.pixels()
    assert page.js("replay.follow(1)") == 1
    at = page.js("replay.screen(1)")
    assert abs(at["x"] - box["width"] / 2) < 1 and abs(at["y"] - box["height"] / 2) < 1
    assert (page.pixels() != whole).any()
    page.js("replay.follow(null)")
    page.js("replay.highlight(null)")
    assert (page.pixels() == whole).all()  # unfollowed: the whole map again, not the last pan
    page.page.dblclick("#map", position={"x": 2, "y": 2})
    assert (page.pixels() == whole).all()


def test_play_advances_and_pauses(page, run):
    page.js("replay.seek(0)")
    page.js("replay.speed = 0; replay.play()")
    page.wait_for("replay.frame >= 5")
    page.js("replay.pause()")
    stopped = page.js("replay.frame")
    assert page.js("replay.playing") is False
    page.page.wait_for_timeout(100)
    assert page.js("replay.frame") == stopped
    assert page.errors == []


def test_paper_scene_page_is_small_and_its_screenshot_not_blank(browser, tmp_path):
    from PIL import Image

    scenario = load_scenario(builtin_scenarios()["paper-fig3"])
    result = build_simulation(scenario).run(seed=scenario.seed)
    run_dir = result.save(tmp_path / "fig3")
    path = replay_page_for_run(run_dir)
    assert path == run_dir / "replay.html"
    assert path.stat().st_size < 1_000_000
    p = Page(browser, path, size=(1100, 640))
    try:
        p.js("i => replay.seek(i)", p.js("Math.round(replay.frames * 0.45)"))
        shot = tmp_path / "replay.png"
        p.page.screenshot(path=str(shot))
        assert p.errors == []
    finally:
        p.close()
    image = np.asarray(Image.open(shot).convert("RGB"))
    colours = np.unique(image.reshape(-1, 3), axis=0)
    assert len(colours) > 50  # map layers, robots, text: far from one flat colour
    assert (image != 255).any(axis=-1).mean() > 0.2
    if os.environ.get("TROOPERS_UPDATE_SCREENSHOT", "") not in ("", "0"):
        Image.open(shot).convert("P", palette=Image.Palette.ADAPTIVE, colors=128).save(DOCS / "replay.png", optimize=True)


def test_the_page_of_a_run_folder_is_that_of_its_replay(run, tmp_path):
    result, snaps, page_path = run
    again = write_replay_page(result, snaps, tmp_path / "again.html")
    assert again.read_bytes() == page_path.read_bytes()


# ------------------------------------------------------------------------- a 3-D run's page
SPACE_MAP = "gen:city:3:nx=96:ny=96:nz=32"


@pytest.fixture(scope="module")
def space_run(tmp_path_factory):
    """A short MAV mission over a city with buildings (90-degree cones), saved as a run folder,
    its replay (result, frames) and its page."""
    from troopers.viz.space import replay_space_run

    out = tmp_path_factory.mktemp("space")
    sc = Scenario(t_max=40.0, seed=1).with_overrides({"map": SPACE_MAP, "robots": 4, "sensor": "cone:90"})
    build_simulation(sc).run(seed=sc.seed).save(out)
    result, frames = replay_space_run(out, max_frames=FRAMES)
    return result, frames, replay_page_for_run(out, out / "replay.html", max_frames=FRAMES)


def test_a_3d_run_has_a_page_with_its_top_view_cones_altitudes_and_side_view(browser, space_run):
    from troopers.viz.replay_page import EXPLORED_SHARE

    result, frames, path = space_run
    p = Page(browser, path)
    try:
        assert not p.errors, p.errors
        assert all(u.startswith(("file:", "data:", "blob:")) for u in p.requests), p.requests
        meta = p.js("replay.meta")
        assert meta["dimension"] == 3 and meta["fov_deg"] == [90.0, 60.0] and p.js("replay.frames") == len(frames)
        quantum, alt_q = meta["quantum"], meta["alt_quantum"]
        known = []
        for f in (0, len(frames) // 2, len(frames) - 1):
            assert p.js(f"replay.seek({f})") == f
            step = frames.steps[f]
            assert p.js("replay.explored()") == pytest.approx(result.explored[step], abs=1e-12)
            for i in range(4):
                r = p.js(f"replay.robot({i})")
                x, y, z = result.trajectories[step, i]
                assert abs(r["x"] - x) <= quantum and abs(r["y"] - y) <= quantum and abs(r["z"] - z) <= alt_q
            known.append(p.js("replay.knownCells()"))
        shares = np.stack(frames.known)
        assert known == sorted(known) and known[-1] == int((shares >= EXPLORED_SHARE).any(axis=0).sum())
        assert p.js("replay.sideDraws") >= 3
        side = p.js("document.getElementById('side').toDataURL('image/png')")
        from PIL import Image

        img = np.asarray(Image.open(io.BytesIO(base64.b64decode(side.split(",", 1)[1]))).convert("RGBA"))
        assert (img[..., 3] > 0).sum() > 500  # the roofs, the band and the MAVs are drawn
        with_cones = p.pixels()
        p.js("replay.toggle('sensors', false)")
        assert (p.pixels() != with_cones).any(axis=-1).sum() > 100  # the cones were drawn
        p.js("replay.toggle('sensors', true)")
        # the leaders' planned paths, recorded per frame, are drawn in the top view
        assert p.js("replay.meta.paths") == sum(len(planned) for planned in frames.paths) > 0
        f = next(f for f, planned in enumerate(frames.paths) if planned)
        p.js(f"replay.seek({f})")
        with_paths = p.pixels()
        p.js("replay.toggle('paths', false)")
        assert (p.pixels() != with_paths).any(axis=-1).sum() > 20
        assert not p.errors, p.errors
    finally:
        p.close()


def test_the_links_drawn_are_the_runs_record_of_them(browser, tmp_path):
    """With random link losses and walls that block links, the page and the frames hold the links
    the run drew at each frame's step (what sub-teams formed from), not the pairs within range."""
    from troopers.snapshots import Recorder

    sc = Scenario(map="office", robots=5, t_max=20.0, comm_range=6.0, link_loss=0.3, walls_block_links=True)
    sim = build_simulation(sc)
    drawn = {}
    rec = Recorder(max_frames=30)

    def both(s):
        rec(s)
        drawn[s.steps] = s.links().tolist()

    result = sim.run(seed=2, on_step=both)
    drawn[sim.steps] = sim.links().tolist()
    snaps = rec.finish(result)
    assert [k.tolist() for k in snaps.links] == [drawn[st] for st in snaps.steps]
    in_range = [radio_links(result.trajectories[st], result.teams[st], 6.0).tolist() for st in snaps.steps]
    assert any(a != b for a, b in zip(in_range, (drawn[st] for st in snaps.steps)))  # losses and walls cut some
    p = Page(browser, write_replay_page(result, snaps, tmp_path / "replay.html"))
    try:
        for f in range(0, len(snaps), 5):
            p.js(f"replay.seek({f})")
            assert p.js("replay.links()") == drawn[snaps.steps[f]]
        assert not p.errors, p.errors
    finally:
        p.close()


def test_a_planar_page_shows_no_side_view(page):
    """The side view (a 3-D run's altitudes) takes no room on a planar run's page."""
    assert page.js("getComputedStyle(document.getElementById('side')).display") == "none"
    assert page.js("replay.sideDraws") == 0
