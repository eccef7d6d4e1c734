"""Figures a reader understands: every robot, role, loss and layer is told apart and named."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from PIL import Image  # noqa: E402

from troopers import Scenario  # noqa: E402
from troopers.scenario import build_simulation  # noqa: E402
from troopers.viz import figures  # noqa: E402
from troopers.viz.style import MAP_LABELS, MAP_LAYERS, map_layout, new_figure  # noqa: E402

pytestmark = pytest.mark.slow  # the fast tier (pytest -m "not slow") leaves these out: CONTRIBUTING.md

@pytest.fixture(scope="module")
def run():
    """Three robots with a 6 m radio range; robot 2 is lost at t = 3 s."""
    sc = Scenario(map="office", robots=3, t_max=8.0, comm_range=6.0, losses=((2, 3.0),))
    return build_simulation(sc).run(seed=0)


def drawn(result, legend="inside"):
    fig = new_figure((8, 6))
    ax = fig.add_subplot()
    artists = figures.plot_map(result, ax=ax, legend=legend)
    return ax, {a.get_gid(): a for a in artists if a.get_gid()}


def legend_labels(ax):
    return [t.get_text() for t in ax.get_legend().get_texts()]


def test_title_names_team_size_sensor_and_comm_range(run):
    ax, _ = drawn(run)
    title = ax.get_title().replace("\n", " ")
    assert "3 robots" in title and "sensor range 2 m" in title and "comm. range 6 m" in title
    unlimited = figures.map_title({**run.summary, "comm_range": None})
    assert "comm. range unlimited" in unlimited


def test_legend_holds_every_layer_and_mark_drawn(run):
    ax, gids = drawn(run)
    labels = legend_labels(ax)
    classes = np.unique(figures.block_classes(figures.belief_classes(run.belief, run.grid.occupied), 1))
    assert {MAP_LABELS[MAP_LAYERS[k]] for k in classes} <= set(labels)
    assert {"driven as leader", "driven as trooper", "start", "final position", "leader at the end",
            "lost here"} <= set(labels)
    assert {f"robot {i}" for i in range(3)} <= set(labels)
    assert {"start", "final", "leader", "lost"} <= set(gids)


def test_one_colour_and_id_per_robot(run):
    _, gids = drawn(run)
    colours = [gids[f"trooper {i}"].get_color() for i in range(3)]
    assert len(set(colours)) == 3
    assert all(gids[f"leader {i}"].get_color() == colours[i] for i in range(3))
    assert [gids[f"id {i}"].get_text() for i in range(3)] == ["0", "1", "2"]


def test_leader_segments_differ_from_trooper_segments(run):
    _, gids = drawn(run)
    lead, troop = gids["leader 0"], gids["trooper 1"]
    assert lead.get_linewidth() > troop.get_linewidth() and lead.get_linestyle() != troop.get_linestyle()
    led = run.roles[1:, 0] == 1
    points = lead.get_xydata()
    assert np.isfinite(points).all(axis=1).sum() >= led.sum()  # robot 0 leads throughout
    assert not np.isfinite(gids["trooper 0"].get_xydata()).any()


def test_lost_robot_is_marked_where_it_was_lost(run):
    _, gids = drawn(run)
    k = int(np.flatnonzero(run.teams[:, 2] == -1)[0])
    assert run.t[k] == pytest.approx(3.0, abs=run.summary.get("dt", 0.1) + 1e-9)
    assert np.allclose(gids["lost"].get_offsets(), run.trajectories[k, 2][None])
    assert figures.lost_steps(run).tolist() == [-1, -1, k]


@pytest.mark.parametrize("width_m, height_m", [(196.0, 118.0), (10.0, 40.0), (12.0, 8.0)])
def test_the_map_axes_has_the_maps_shape(width_m, height_m):
    (w, h), (_, _, aw, ah) = map_layout(width_m, height_m)
    assert (aw * w) / (ah * h) == pytest.approx(width_m / height_m)


def test_map_png_of_a_wide_map_is_wide_and_of_a_tall_map_tall(tmp_path):
    from troopers.grid import Grid

    def saved(shape):
        grid = Grid(np.zeros(shape, bool), 0.1, name="box")
        r = fake_result(grid)
        figures.save_figures(r, tmp_path)
        with Image.open(tmp_path / "map.png") as im:
            return im.size

    wide, tall = saved((118, 196)), saved((400, 100))
    assert wide[0] / wide[1] > 1.5 and tall[0] / tall[1] < 0.8


def fake_result(grid):
    n = 2
    traj = np.array([[[1.0, 1.0], [2.0, 1.0]], [[1.5, 1.5], [2.5, 1.2]]])
    return type("R", (), {
        "grid": grid, "belief": np.zeros(grid.shape, np.int8), "trajectories": traj,
        "roles": np.array([[1, 0], [1, 0]]), "teams": np.zeros((2, n), int), "events": [],
        "t": np.array([0.0, 0.1]), "explored": np.array([0.5, 1.0]),
        "summary": {"strategy": "leader", "map": grid.name, "termination": "complete", "explored_fraction": 1.0,
                    "sim_time": 0.1, "robots": n, "sensor_range": 2.0, "comm_range": None}})()


def test_writing_figures_never_imports_pyplot(tmp_path):
    code = textwrap.dedent(f"""
        import sys
        import numpy as np
        sys.path.insert(0, {str(__file__.rsplit('/', 1)[0])!r})
        from test_figures import fake_result
        from troopers.compare import Comparison
        from troopers.grid import Grid
        from troopers.viz import save_comparison_figure, save_figures, save_map_preview
        g = Grid(np.zeros((50, 80), bool), 0.1, name="box")
        save_figures(fake_result(g), {str(tmp_path)!r})
        save_map_preview(g, (4.0, 2.5), {str(tmp_path / 'preview.png')!r})
        curve = (np.array([0.0, 1.0]), np.array([0.2, 1.0]))
        c = Comparison(runs=[{{"strategy": "a"}}], curves={{"a": [curve, curve]}})
        save_comparison_figure(c, {str(tmp_path / 'cmp.png')!r}, "t")
        assert "matplotlib.pyplot" not in sys.modules, "pyplot imported"
    """)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cmp.png", "coverage.png", "map.png", "preview.png"]


def test_map_preview_marks_the_default_start_and_has_a_legend(tmp_path, monkeypatch):
    from troopers.grid import Grid

    grid = Grid(np.pad(np.zeros((40, 60), bool), 1, constant_values=True), 0.1, name="walled")
    seen = {}
    monkeypatch.setattr(figures, "save_png", lambda fig, path, dpi: seen.setdefault("fig", fig))
    figures.save_map_preview(grid, (3.05, 2.05), tmp_path / "m.png")
    ax = seen["fig"].axes[0]
    assert {"free", "obstacle", "default start (3.0, 2.0)"} <= set(legend_labels(ax))
    (start,) = [line for line in ax.get_lines() if line.get_marker() == "P"]
    assert start.get_xydata().tolist() == [[3.05, 2.05]]


def test_comparison_band_says_it_is_the_min_max_range():
    from troopers.compare import Comparison

    curve = (np.array([0.0, 1.0]), np.array([0.2, 1.0]))
    fig = new_figure((6, 4))
    ax = fig.add_subplot()
    Comparison(runs=[], curves={"leader": [curve, curve], "field": [curve]}).plot(ax=ax)
    labels = legend_labels(ax)
    assert "leader: mean of 2 seeds" in labels and any("min-max" in label for label in labels)


# ------------------------------------------------------------------------------------ sweeps
def sweep_rows():
    rows = []
    for s in ("leader", "field", "nearest", "random"):
        for n in (2, 4):
            for seed in range(3):
                t_99 = None if (seed == 2 and s == "field") or s == "random" else 100.0 + seed
                rows.append({"status": "ok", "map.source": "a-rather-long-map-name-of-a-store-with-many-aisles-7.yaml",
                             "map": "m", "strategy": s, "robots": n, "team.robots": n, "strategy.name": s,
                             "t_max": 300.0, "t_99": t_99, "trial_id": f"{s}{n}{seed}"})
    return rows, ["map.source", "team.robots", "strategy.name"]


def test_sweep_points_are_dodged_medians_that_count_the_runs_that_never_reached_99():
    from troopers.viz.sweeps import plot_t99_vs_team

    rows, keys = sweep_rows()
    fig = plot_t99_vs_team(rows, keys)
    ax = fig.axes[0]
    lines = {line.get_label(): line for line in ax.get_lines() if not line.get_label().startswith("_")}
    assert sorted(lines) == ["field", "leader", "nearest", "random"]
    xs = [tuple(line.get_xdata()) for line in lines.values()]
    assert len({x[0] for x in xs}) == 4  # one x per strategy at each team size
    assert all(abs(x[0] - 2) < 1 and abs(x[1] - 4) < 1 for x in xs)  # nearer its own size than the next
    assert list(lines["leader"].get_ydata()) == [101.0, 101.0]  # the median of 100, 101, 102
    assert list(lines["random"].get_ydata()) == [300.0, 300.0]  # never reached: drawn at t_max, not left out
    notes = [t.get_text() for t in ax.texts]
    assert notes.count("2/3") == 2 and notes.count("0/3") == 2 and "3/3" not in notes  # only where some failed
    bottom, top = ax.get_ylim()
    for bars in ax.collections:  # every bar lies within [0, t_max]
        for segment in bars.get_segments():
            assert all(0.0 <= y <= 300.0 for _, y in segment)
    texts = [fig._suptitle.get_text(), ax.get_ylabel()]
    assert any("median" in t for t in texts) and any("t_max" in t for t in texts)
    assert all(len(line) <= 52 for line in ax.get_title().split("\n"))
