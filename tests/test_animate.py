"""Animation frames: the map is drawn the right way up, in metres, and every snapshot is a frame;
robots, leaders' paths, radio links and sensor discs are drawn and named."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from PIL import Image  # noqa: E402

from troopers import Scenario  # noqa: E402
from troopers.scenario import build_simulation  # noqa: E402
from troopers.snapshots import Recorder  # noqa: E402
from troopers.viz.animate import FrameCanvas, write_animation  # noqa: E402
from troopers.viz.figures import MAP_COLOURS  # noqa: E402

pytestmark = pytest.mark.slow  # the fast tier (pytest -m "not slow") leaves these out: CONTRIBUTING.md

@pytest.fixture(scope="module")
def run():
    rec = Recorder(max_frames=5)
    result = build_simulation(Scenario(map="office", robots=2, t_max=6.0, losses=((1, 3.0),))).run(seed=0, on_step=rec)
    return result, rec.finish(result)


def pixel(canvas: FrameCanvas, frame: np.ndarray, x: float, y: float) -> tuple[int, ...]:
    """The colour of the frame at world point (x, y) in metres."""
    px, py = canvas._image.axes.transData.transform((x, y))
    return tuple(frame[int(round(frame.shape[0] - py)), int(round(px))])


def test_frame_is_upright_and_in_metres(run):
    result, _ = run
    canvas = FrameCanvas(result)
    g = result.grid
    known = np.full(g.shape, -1, np.int8)
    known[:20, :40] = 0  # the bottom-left 2 m x 1 m of the map is known free
    frame = canvas.draw(0, known)
    white, grey = (np.array(MAP_COLOURS[k]) * 255 for k in ("explored free", "unexplored"))
    assert np.allclose(pixel(canvas, frame, 1.0, 0.5), white, atol=1)
    assert np.allclose(pixel(canvas, frame, 1.0, g.height_m - 0.5), grey, atol=1)  # row 0 is at the bottom
    assert np.allclose(pixel(canvas, frame, g.width_m - 1.0, 0.5), grey, atol=1)
    assert canvas._image.axes.get_xlim() == (0.0, g.width_m)


@pytest.mark.parametrize("factor", [1, 3])
def test_map_image_updated_in_place_equals_a_full_redraw(run, factor):
    from troopers.viz.animate import MapImage, block_classes
    from troopers.viz.figures import belief_classes

    result, snaps = run
    image = MapImage(result.grid.occupied, factor)
    frames = [k.copy() for k in snaps.beliefs()]
    for known in frames + frames[:1]:  # forwards, then back to the first frame
        full = block_classes(belief_classes(known, result.grid.occupied), factor)
        assert (image.update(known) == full).all()


def test_lost_robot_is_drawn_as_lost(run):
    result, _ = run
    canvas = FrameCanvas(result)
    canvas.draw(result.steps, result.belief)
    assert len(canvas._lost_marks.get_offsets()) == 1 and not canvas._discs[1].get_visible()
    canvas.draw(1, result.belief)
    assert len(canvas._lost_marks.get_offsets()) == 0


def test_gif_has_one_frame_per_snapshot(run, tmp_path):
    result, snaps = run
    written = write_animation(result, snaps, tmp_path / "a.gif", fps=10)
    with Image.open(written[0]) as im:
        assert im.n_frames == len(snaps) and im.size == (864, 576)
    assert [p.name for p in tmp_path.iterdir()] == ["a.gif"]  # no temporary file left


@pytest.fixture(scope="module")
def limited():
    """Three robots with a 6 m radio range (sub-teams form)."""
    rec = Recorder(max_frames=8)
    result = build_simulation(Scenario(map="office", robots=3, t_max=10.0, comm_range=6.0)).run(seed=0, on_step=rec)
    return result, rec.finish(result)


def legend_labels(canvas: FrameCanvas) -> set[str]:
    return {t.get_text() for t in canvas._fig.legends[0].get_texts()}


def test_leaders_planned_path_and_target_are_recorded_and_drawn(limited):
    result, snaps = limited
    frame = next(k for k, p in enumerate(snaps.paths) if 0 in p)  # robot 0 leads from the start
    path = snaps.paths[frame][0]
    assert path.ndim == 2 and path.shape[1] == 2 and len(path) >= 1
    canvas = FrameCanvas(result)
    canvas.draw(snaps.steps[frame], result.belief, snaps.paths[frame])
    targets = canvas._plans.targets.get_offsets()
    assert len(targets) == len(snaps.paths[frame]) and np.allclose(targets[0], path[-1])
    assert np.allclose(canvas._plans.lines.get_segments()[0][0], result.trajectories[snaps.steps[frame], 0])
    assert {"planned path", "target of the path", "leader"} <= legend_labels(canvas)


def test_radio_links_join_the_robots_of_a_sub_team_within_range(limited, run):
    from troopers.viz.animate import radio_links

    result, _ = limited
    canvas = FrameCanvas(result)
    for step in (0, result.steps):
        canvas.draw(step, result.belief)
        xy, teams = result.trajectories[step], result.teams[step]
        links = radio_links(xy, teams, 6.0)
        assert len(canvas._links.get_segments()) == len(links)
        assert all(teams[i] == teams[j] and np.hypot(*(xy[i] - xy[j])) <= 6.0 for i, j in links)
        assert f"{len(np.unique(teams))} sub-team" in canvas._teams.get_text()
    assert "radio link (<= 6 m)" in legend_labels(canvas)
    unlimited = FrameCanvas(run[0])
    unlimited.draw(1, run[0].belief)
    assert len(unlimited._links.get_segments()) == 0 and not any("radio" in t for t in legend_labels(unlimited))


def test_robot_ids_follow_the_robots(limited):
    result, _ = limited
    canvas = FrameCanvas(result)
    canvas.draw(result.steps, result.belief)
    xy = result.trajectories[result.steps]
    for i, label in enumerate(canvas._ids):
        assert label.get_text() == str(i) and np.hypot(*(np.array(label.get_position()) - xy[i])) < 0.5


def test_sensor_discs_are_never_drawn_past_the_map(run):
    result, _ = run
    canvas = FrameCanvas(result)
    with_discs = canvas.draw(0, result.belief)  # the robots start 1 m from the map's edge, r = 2 m
    for disc in canvas._discs:
        disc.set_alpha(0.0)
    without = canvas.draw(0, result.belief)
    rows, cols = np.nonzero((with_discs != without).any(axis=2))
    assert len(rows) > 0
    box = canvas._image.axes.bbox  # display pixels, y from the bottom
    assert cols.min() >= box.x0 - 1 and cols.max() <= box.x1 + 1
    ys = with_discs.shape[0] - rows
    assert ys.min() >= box.y0 - 1 and ys.max() <= box.y1 + 1


def test_the_legend_names_every_layer_and_mark(limited):
    from troopers.viz.style import MAP_LABELS

    canvas = FrameCanvas(limited[0])
    assert set(MAP_LABELS.values()) | {"start", "trooper (id beside it)", "lost", "sensor range (2 m)"} <= \
        legend_labels(canvas)


def test_a_large_map_is_shown_around_what_the_team_explored():
    from troopers.grid import Grid
    from troopers.viz.animate import view_window

    grid = Grid(np.zeros((2000, 3000), bool), 0.05)
    known = np.full(grid.shape, -1, np.int8)
    known[1000:1100, 1500:1700] = 0
    fake = type("R", (), {"grid": grid, "belief": known, "trajectories": np.array([[[80.0, 52.0]]]),
                          "summary": {"sensor_range": 2.0}})()
    r0, r1, c0, c1 = view_window(fake)
    assert (r0, c0) == (1000 - 60, 1500 - 60) and (r1, c1) == (1100 + 60, 1700 + 60)


# ------------------------------------------------------------------------------ the commands
@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    from troopers.cli import main

    out = tmp_path_factory.mktemp("anim") / "run"
    assert main(["run", "--map", "open", "--robots", "2", "--start", "1,1", "--t-max", "4", "--animate",
                 "--no-figures", "--quiet", "--out", str(out)]) == 0
    return out


def test_run_animate_writes_the_animation(run_dir):
    import json

    from troopers.viz.animate import mp4_available

    steps = json.loads((run_dir / "summary.json").read_text())["steps"]
    with Image.open(run_dir / "animation.gif") as im:
        assert im.n_frames == steps + 1  # under the cap of 150 frames: t = 0 and one per step
    assert (run_dir / "animation.mp4").is_file() == mp4_available()


def test_animate_replays_a_run_folder(run_dir, tmp_path, capsys):
    from troopers.cli import main

    assert main(["animate", str(run_dir), "--frames", "12", "--fps", "5", "--out", str(tmp_path / "a.gif")]) == 0
    with Image.open(tmp_path / "a.gif") as im:
        assert 10 <= im.n_frames <= 12
    assert "a.gif" in capsys.readouterr().out


@pytest.mark.parametrize("args, message", [
    (["{missing}"], "not a folder"),
    (["{empty}"], "manifest.json: manifest file not found"),
    (["{run}", "--frames", "1"], "--frames 1"),
    (["{run}", "--fps", "0"], "--fps 0"),
    (["{run}", "--fps", "nan"], "--fps nan"),
    (["{run}", "--out", "{tmp}/a.txt"], "must end in .gif or .mp4"),
    (["{run}", "--out", "{file}/a.gif"], "cannot write"),
])
def test_animate_bad_input(run_dir, tmp_path, capsys, args, message):
    from troopers.cli import main

    (tmp_path / "empty").mkdir()
    (tmp_path / "file").write_text("x")
    fill = {"missing": tmp_path / "missing", "empty": tmp_path / "empty", "run": run_dir, "tmp": tmp_path,
            "file": tmp_path / "file"}
    before = sorted(p.name for p in run_dir.iterdir())
    assert main(["animate", *(a.format(**fill) for a in args)]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert sorted(p.name for p in run_dir.iterdir()) == before and not list(tmp_path.glob("*.gif"))


def test_animate_refuses_a_replay_that_diverges(run_dir, tmp_path, capsys):
    import json
    import shutil

    from troopers.cli import main

    copy = tmp_path / "run"
    shutil.copytree(run_dir, copy)
    summary = json.loads((copy / "summary.json").read_text())
    summary["explored_fraction"] = 0.5
    (copy / "summary.json").write_text(json.dumps(summary))
    assert main(["animate", str(copy), "--out", str(tmp_path / "x.gif")]) == 2
    assert "does not reproduce" in capsys.readouterr().err and not (tmp_path / "x.gif").exists()


def test_written_files_are_readable_like_any_other(run_dir):
    import os
    import stat

    umask = os.umask(0)
    os.umask(umask)
    for f in run_dir.iterdir():
        assert stat.S_IMODE(f.stat().st_mode) == 0o666 & ~umask, f.name


def test_the_map_figure_of_a_large_map_is_drawn_in_blocks(monkeypatch):
    """A map wider than MAP_MAX_PIXELS is drawn from blocks of cells (memory grows with the
    figure, not the map), in metres, and a wall one cell thin stays visible."""
    import matplotlib.pyplot as plt

    from troopers.grid import Grid
    from troopers.viz import figures

    monkeypatch.setattr(figures, "MAP_MAX_PIXELS", 50)
    occ = np.zeros((120, 230), bool)
    occ[:, 101] = True  # one cell thin
    grid = Grid(occ, 0.05, name="wide")
    known = np.where(occ, 1, 0).astype(np.int8)
    traj = np.zeros((2, 1, 2))
    fake = type("R", (), {"grid": grid, "belief": known, "trajectories": traj, "roles": np.zeros((2, 1), int),
                          "summary": {"strategy": "s", "map": "wide", "termination": "t", "explored_fraction": 1.0,
                                      "sim_time": 1.0}})()
    fig, ax = plt.subplots()
    image = figures.plot_map(fake, ax=ax)[0]
    data = image.get_array()
    assert data.shape[:2] == (24, 46)  # blocks of 5 x 5 cells
    assert (data[:, 20] == figures.MAP_LUT[3]).all()  # the wall's column of blocks
    assert image.get_extent() == pytest.approx((0.0, 46 * 0.25, 0.0, 24 * 0.25))
    assert ax.get_xlim() == pytest.approx((0.0, 230 * 0.05))
    plt.close(fig)


def test_segments_driven_as_leader_and_as_trooper_are_drawn_apart_as_in_the_map(run):
    """The GIF's trajectories: a thick solid line where a robot led, a thin dashed one where it
    followed the field (map.png's styles), together exactly the robot's path so far."""
    result, snaps = run
    canvas = FrameCanvas(result)
    step = snaps.steps[-1]
    canvas.draw(step, result.belief)
    led = np.asarray(result.roles)[1:] == 1
    assert led.any() and (~led).any()  # the run has both
    for i, (lead, troop) in enumerate(canvas._paths):
        assert lead.get_linewidth() > troop.get_linewidth() and troop.get_linestyle() != lead.get_linestyle()
        end = min(step, len(result.t) - 1) if canvas._lost[i] < 0 or canvas._lost[i] > step else canvas._lost[i]
        segments = led[:end, i]
        drawn = sum(int(np.isnan(np.asarray(line.get_xdata(), dtype=float)).sum()) for line in (lead, troop))
        changes = int(np.count_nonzero(np.diff(segments.astype(int)))) + 1 if end > 0 else 0
        assert drawn == changes  # one NaN-terminated piece per run of equal roles
    assert {"driven as leader", "driven as trooper"} <= legend_labels(canvas)
