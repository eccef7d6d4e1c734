"""Figures and animations of 3-D runs: the files are written at the expected size, the top view
keeps the scene's shape and marks what is unexplored, the 3-D view draws every MAV, and the
recorder's frames stay few, small and monotone."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

pytestmark = pytest.mark.slow  # the fast tier (pytest -m "not slow") leaves these out: CONTRIBUTING.md

matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")

from PIL import Image  # noqa: E402

from troopers.params import SimConfig  # noqa: E402
from troopers.space import VoxelWorld, city  # noqa: E402
from troopers.space.sim import SpaceSimulation  # noqa: E402
from troopers.viz import space as sv  # noqa: E402
from troopers.viz.style import new_figure  # noqa: E402


def small_city() -> VoxelWorld:
    """24 m x 20 m x 8 m with small blocks, so that a short run meets a building."""
    return city(1, nx=48, ny=40, nz=16, street_m=(3, 4), block_m=(6, 9), height_m=(2, 6))


@pytest.fixture(scope="module")
def run():
    rec = sv.SpaceRecorder(max_frames=8)
    sim = SpaceSimulation(small_city(), 3, "leader", SimConfig(sensor_range=5.0, t_max=20.0))
    result = sim.run(seed=0, on_step=rec)
    return result, rec.finish(result)


def gids(artists) -> set[str]:
    return {a.get_gid() for a in artists if a.get_gid()}


def test_save_space_figures_writes_the_planar_names_and_map3d(run, tmp_path):
    result, _ = run
    written = sv.save_space_figures(result, tmp_path / "out")
    assert [p.name for p in written] == ["map.png", "map3d.png", "coverage.png"]
    for p in written:
        assert p.stat().st_size > 1000
        with Image.open(p) as im:
            assert im.format == "PNG" and min(im.size) > 200


def test_top_view_keeps_the_scene_shape(run):
    result, _ = run
    fig = new_figure((9, 6))
    ax = fig.add_axes((0.08, 0.1, 0.5, 0.8))
    artists = sv.plot_city_top(result, ax=ax)
    fig.canvas.draw()
    image = next(a for a in artists if a.get_gid() == "heights")
    sx, sy, _ = result.grid.size_m
    assert image.get_extent() == pytest.approx((0.0, sx, 0.0, sy))
    box = ax.get_window_extent()
    assert box.width / box.height == pytest.approx(sx / sy, rel=0.02)  # 1.2, not the axes' 0.94
    assert (ax.get_xlim(), ax.get_ylim()) == ((0.0, sx), (0.0, sy))


def test_top_view_artists_and_legend(run):
    result, _ = run
    ax = new_figure((9, 6)).add_subplot()
    names = gids(sv.plot_city_top(result, ax=ax))
    assert {"heights", "unseen", "start", "colorbar", "legend"} <= names
    assert {f"id {i}" for i in range(3)} <= names
    assert any(n.startswith("leader ") for n in names) and any(n.startswith("trooper ") for n in names)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert {"flown as leader", "flown as trooper", "start", "MAV 0", "MAV 2"} <= set(labels)
    title = ax.get_title().replace("\n", " ")
    assert "3 MAVs" in title and "cone 90 x 60 deg" in title and "sensor range 5 m" in title


def test_a_top_view_line_is_the_trajectory_in_x_y():
    occ = np.zeros((6, 12, 12), bool)
    occ[0] = True
    sim = SpaceSimulation(VoxelWorld(occ, 0.5, floor=0.5), 2, "nearest", SimConfig(sensor_range=3.0, t_max=10.0))
    result = sim.run(seed=1)
    artists = sv.plot_city_top(result, ax=new_figure((6, 5)).add_subplot(), legend=None)
    line = next(a for a in artists if a.get_gid() == "robot 1")  # nearest has no roles: one plain line
    assert np.allclose(np.column_stack(line.get_data()), result.trajectories[:, 1, :2])


def test_unexplored_haze_follows_the_known_share_of_each_column(run):
    result, _ = run
    world = result.grid
    frac = sv.column_known_fraction(world, result.belief)
    fly = world.flyable.any(axis=0)
    assert np.isnan(frac[~fly]).all() and ((frac[fly] >= 0) & (frac[fly] <= 1)).all()
    assert 0 < np.nanmean(frac) < 1  # a short run: part seen, part not
    ax = new_figure((6, 5)).add_subplot()
    haze = next(a for a in sv.plot_city_top(result, ax=ax) if a.get_gid() == "unseen")
    alpha = haze.get_array()[..., 3]
    assert np.allclose(alpha[fly], sv.UNSEEN_ALPHA * (1 - frac[fly]))
    # everything known: no haze at all
    known = np.zeros(world.shape, np.int8)
    assert np.nanmin(sv.column_known_fraction(world, known)) == 1.0
    # two sub-teams' beliefs count together
    a, b = np.full(world.shape, -1, np.int8), np.full(world.shape, -1, np.int8)
    a[:, :, :24], b[:, :, 24:] = 0, 0
    assert np.nanmin(sv.column_known_fraction(world, [a, b])) == 1.0


def test_bare_scene_top_view_has_heights_and_no_run():
    world = small_city()
    ax = new_figure((6, 5)).add_subplot()
    artists = sv.plot_city_top(world, ax=ax)
    assert gids(artists) == {"heights", "colorbar"}
    image = artists[0]
    assert image.get_array().max() == pytest.approx(world.heights().max())
    assert "24 m x 20 m" in ax.get_title()


def test_3d_view_draws_every_trajectory_over_the_buildings(run):
    result, _ = run
    fig = new_figure((6, 5))
    ax = fig.add_subplot(projection="3d")
    artists = sv.plot_trajectories_3d(result, ax=ax)
    names = gids(artists)
    assert {"buildings", "start", "final", "robot 0", "robot 1", "robot 2"} <= names
    line = next(a for a in artists if a.get_gid() == "robot 2")
    assert np.allclose(np.column_stack(line.get_data_3d()), result.trajectories[:, 2])
    sx, sy, sz = result.grid.size_m
    assert ax.get_xlim() == (0.0, sx) and ax.get_zlim() == (0.0, sz)
    fig.canvas.draw()


def test_3d_buildings_are_capped_per_side():
    world = city(0, nx=400, ny=400, nz=20)
    X, Y, Z = sv.step_surface(world, 48)
    assert X.shape == Y.shape == Z.shape and max(X.shape) <= 2 * 48
    assert Z.max() == pytest.approx(world.heights().max())
    assert X.min() == 0.0 and X.max() == pytest.approx(world.size_m[0])
    assert (np.diff(X, axis=1) >= 0).all() and (np.diff(Y, axis=0) >= 0).all()


def test_recorder_keeps_few_evenly_spaced_monotone_frames(run):
    result, frames = run
    assert 4 <= len(frames) <= 9
    assert frames.steps[-1] == result.steps and frames.t[-1] == pytest.approx(result.t[-1])
    gaps = np.diff(frames.steps[:-1])
    assert len(set(gaps.tolist())) == 1  # evenly spaced but for the final state
    ny, nx = result.grid.shape[1:]
    for a, b in zip(frames.known, frames.known[1:]):
        assert a.dtype == np.uint8 and a.shape == (ny, nx)
        assert (b >= a).all()  # knowledge only grows
    assert frames.explored == sorted(frames.explored)
    assert all(p.shape == (3, 3) for p in frames.pos)
    # t = 0 with the roles of the first decision; the trails are every step flown, not frame to frame
    assert frames.steps[0] == 0 and frames.roles[0].tolist() == result.roles[0].tolist() == [1, 0, 0]
    assert np.array_equal(frames.tracks, result.trajectories)


def test_recorder_spaces_its_first_frames_by_the_time_limit():
    occ = np.zeros((6, 12, 12), bool)
    occ[0] = True
    sim = SpaceSimulation(VoxelWorld(occ, 0.5, floor=0.5), 2, "nearest", SimConfig(sensor_range=3.0, t_max=600.0))
    sim.reset(0)
    sim.step()
    rec = sv.SpaceRecorder(max_frames=10, every=3)
    rec(sim)
    assert rec.every == 6000 // 40  # a run to 600 s thins twice at most
    short = sv.SpaceRecorder(max_frames=10, every=3)
    brief = SpaceSimulation(VoxelWorld(occ, 0.5, floor=0.5), 2, "nearest", SimConfig(sensor_range=3.0, t_max=5.0))
    brief.reset(0)
    brief.step()
    short(brief)
    assert short.every == 3  # never fewer frames than asked for


def test_recorder_frames_are_2d_and_bounded_on_a_large_scene():
    world = city(0, nx=400, ny=400, nz=20)
    rec = sv.SpaceRecorder(max_frames=4, max_columns=100)
    sim = SpaceSimulation(world, 2, "nearest", SimConfig(sensor_range=5.0, t_max=2.0))
    result = sim.run(seed=0, on_step=rec)
    frames = rec.finish(result)
    assert frames.factor == 4 and frames.known[0].shape == (100, 100)
    assert len(frames) <= 5 and frames.nbytes() < 5 * 100 * 100 + 1000


def test_animation_is_a_gif_of_every_frame(run, tmp_path):
    _, frames = run
    path = sv.animate_space(frames, tmp_path / "run.gif", size=(640, 448), dpi=80)
    with Image.open(path) as im:
        assert im.format == "GIF" and im.size == (640, 448) and im.n_frames == len(frames)


def test_a_frame_draws_the_planned_paths_the_run_recorded(run):
    """The recorder keeps each frame's paths left (the loop's one record of them); the frame
    draws them from each MAV to its target, and drawing none changes the picture."""
    import copy

    _, frames = run
    k = next(k for k, planned in enumerate(frames.paths) if planned)
    assert all(np.asarray(p).shape[1] == 3 for p in frames.paths[k].values())
    canvas = sv._SpaceCanvas(frames, (640, 448), 80, inset=False)
    drawn = canvas.draw(k)
    targets = canvas._plans.targets.get_offsets()
    assert np.allclose(targets, [np.asarray(p)[-1, :2] for _, p in sorted(frames.paths[k].items())])
    bare = copy.copy(frames)
    bare.paths = [{} for _ in frames.paths]
    assert (sv._SpaceCanvas(bare, (640, 448), 80, inset=False).draw(k) != drawn).any(axis=-1).sum() > 10


def test_animation_from_a_simulation_and_without_inset(tmp_path):
    occ = np.zeros((6, 12, 12), bool)
    occ[0] = True
    sim = SpaceSimulation(VoxelWorld(occ, 0.5, floor=0.5), 2, "leader", SimConfig(sensor_range=3.0, t_max=6.0))
    path = sv.animate_space(sim, tmp_path / "sim.gif", seed=2, inset=False, max_frames=4, size=(480, 320), dpi=64)
    with Image.open(path) as im:
        assert im.size == (480, 320) and 2 <= im.n_frames <= 5


def test_bad_input():
    with pytest.raises(TypeError, match="VoxelWorld"):
        sv.plot_city_top("city", ax=new_figure((4, 4)).add_subplot())
    with pytest.raises(TypeError, match="bare scene"):
        sv.plot_trajectories_3d(small_city(), ax=new_figure((4, 4)).add_subplot(projection="3d"))
    with pytest.raises(ValueError, match="no frame"):
        sv.animate_space(sv.SpaceRecorder(), "never.gif")
    with pytest.raises(ValueError, match="max_frames"):
        sv.SpaceRecorder(max_frames=1)


def test_the_3d_core_imports_no_plotting():
    code = textwrap.dedent("""
        import sys
        import troopers.space, troopers.space.sim
        assert "matplotlib" not in sys.modules and "troopers.viz.space" not in sys.modules
    """)
    subprocess.run([sys.executable, "-c", code], check=True)


def test_a_lost_mav_is_a_cross_where_it_was_lost(tmp_path):
    occ = np.zeros((6, 12, 12), bool)
    occ[0] = True
    cfg = SimConfig(sensor_range=3.0, t_max=4.0, losses=((1, 2.0),), comm_range=10.0)
    rec = sv.SpaceRecorder(max_frames=6)
    sim = SpaceSimulation(VoxelWorld(occ, 0.5, floor=0.5), 3, "leader", cfg)
    result = sim.run(seed=0, on_step=rec)
    artists = sv.plot_city_top(result, ax=new_figure((6, 5)).add_subplot())
    lost = next(a for a in artists if a.get_gid() == "lost")
    k = int(np.argmax(result.teams[:, 1] < 0))
    assert np.allclose(lost.get_offsets(), [result.trajectories[k, 1, :2]])
    frames = rec.finish(result)
    assert frames.teams[-1][1] == -1
    path = sv.animate_space(frames, tmp_path / "lost.gif", size=(480, 320), dpi=64, inset=False)
    assert path.stat().st_size > 0
