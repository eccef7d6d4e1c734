"""One strategy protocol for the plane and for space: the same :class:`TeamView`, :class:`Action`
and registry on a planar map and in a voxel scene (the 3-D answers checked against full searches)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import troopers
from troopers import Scenario
from troopers.belief import BeliefMap
from troopers.errors import ScenarioError, StrategyError
from troopers.params import SimConfig
from troopers.policies import Action, make_policy, register_strategy
from troopers.policies.planned import _frontier_targets, _frontier_targets_nd, frontier_targets
from troopers.scenario import build_simulation, run_scenario
from troopers.space import VoxelWorld
from troopers.space.sim import SpaceSimulation

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "gain_frontier.py"
CITY = "gen:city:2:nx=40:ny=40:nz=12"


def _view(dimension: int):
    """A run of 3 robots after its first steps: on the open room, or on a small city."""
    sim = build_simulation(Scenario(map="open" if dimension == 2 else CITY, robots=3, strategy="nearest",
                                    t_max=30.0, seed=2))
    sim.reset(2)
    for _ in range(15):
        sim.step()
    return sim, sim.view


@pytest.mark.parametrize("dimension", [2, 3])
def test_a_plugin_written_once_runs_on_a_map_and_on_a_city(dimension):
    sc = Scenario(map="paper-fig3" if dimension == 2 else CITY, robots=3, strategy="gain", plugins=(str(EXAMPLE),),
                  t_max=20.0, seed=1)
    r = run_scenario(sc)
    assert r.summary["strategy"] == "gain" and r.trajectories.shape[1:] == (3, dimension)
    assert r.summary["explored_fraction"] > 0.2 and r.summary["wall_contacts"] == 0


@pytest.mark.parametrize("dimension", [2, 3])
def test_the_view_answers_in_the_same_shapes(dimension):
    sim, view = _view(dimension)
    n = view.n_robots
    assert view.dimension == dimension == len(view.shape)
    for a in (view.xy, view.xy_cells, view.vel):
        assert a.shape == (n, dimension) and not a.flags.writeable
    assert view.yaw.shape == view.pitch.shape == (n,)
    np.testing.assert_allclose(view.to_world(view.xy_cells), view.xy)
    belief = view.belief(0)
    cells = belief.frontier_cells()
    assert len(cells) == belief.n_frontier > 0 and belief.frontier_at(cells).all()
    index = np.unravel_index(cells, view.shape)
    assert belief.is_frontier(*index).all()
    assert not belief.frontier_at(np.flatnonzero(belief.known.ravel() != 0)).any()  # only known-free cells
    centres = view.to_world(np.stack(index[::-1], axis=-1) + 0.5)
    np.testing.assert_allclose(view.cell_centres(cells), centres)
    seen = view.sensed_robots()
    assert seen.shape == (n, n) and (seen == seen.T).all() and not seen.diagonal().any()
    assert (view.band is None) == (dimension == 2)


def test_voxel_planning_answers_match_a_full_search():
    sim, view = _view(3)
    planning = view.planning
    for robot in range(view.n_robots):
        field = planning.distance_field(robot).ravel()
        reachable = np.flatnonzero(np.isfinite(field))
        rng = np.random.default_rng(robot)
        targets = rng.choice(field.size, 40, replace=False)
        targets[:5] = rng.choice(reachable, 5, replace=False)
        np.testing.assert_allclose(planning.distances(robot, targets), field[targets])
        radius = float(np.median(field[reachable]))
        within = planning.distances(robot, targets, radius)
        np.testing.assert_allclose(within, np.where(field[targets] <= radius, field[targets], np.inf))
        route = planning.closest_of(robot, targets)
        assert route.target == targets[route.index] and route.distance == pytest.approx(field[targets].min())
        np.testing.assert_allclose(route.waypoints[-1], view.cell_centres(np.array([route.target]))[0])
        frontier = planning.closest_frontier(robot)
        on_frontier = view.belief_of(robot).frontier_cells()
        assert frontier.target in on_frontier
        assert field[frontier.target] == pytest.approx(field[on_frontier].min())
    walls = np.flatnonzero(sim.world.truth.ravel() == 1)[:3]
    assert planning.route_to(0, int(walls[0])) is None and planning.closest_of(0, walls) is None
    with pytest.raises(ScenarioError, match="plain shortest paths"):
        planning.cost(clearance=0.4, clearance_weight=10.0)


def test_a_3d_implementation_registered_for_dimension_3_is_taken_in_space():
    class Everywhere:
        name = "dim-test"

        def __init__(self, speed: float = 1.0):
            self.speed = speed

        def reset(self, view, rng):
            pass

        def act(self, view):
            return Action(follow=np.zeros(view.n_robots, bool))

    class InSpace(Everywhere):
        def __init__(self, height: float = 2.0):
            self.height = height

    register_strategy("dim-test")(Everywhere)
    assert type(make_policy("dim-test", 3)) is Everywhere  # a general strategy runs in 3-D as it is
    register_strategy("dim-test", dimension=3)(InSpace)
    assert type(make_policy("dim-test")) is Everywhere and type(make_policy("dim-test", 3)) is InSpace
    assert make_policy("dim-test", 3, height=4.0).height == 4.0
    with pytest.raises(ScenarioError, match="no parameter 'speed'"):
        make_policy("dim-test", 3, speed=2.0)
    class PlanarOnly(Everywhere):
        dimensions = (2,)

    register_strategy("dim-planar")(PlanarOnly)
    with pytest.raises(ScenarioError, match="strategy 'dim-planar' runs on planar maps only"):
        make_policy("dim-planar", 3)
    assert type(make_policy("troopers", 3)).__name__ == "CoordinatedMAVs"
    with pytest.raises(ScenarioError, match="dimension"):
        register_strategy("dim-test", dimension=4)


class _Steer:
    """Holds robot 0 in place and, optionally, asks for a sensor heading."""

    name = "steer"

    def __init__(self, face: bool):
        self.face = face

    def reset(self, view, rng):
        pass

    def act(self, view):
        n, d = view.n_robots, view.dimension
        hover = np.zeros(n, bool)
        hover[0] = True
        force = np.tile(np.eye(d)[0], (n, 1))  # everyone pushed along +x
        return Action(follow=np.zeros(n, bool), force=force, damping=1.0, hover=hover,
                      face_yaw=np.full(n, 0.5) if self.face else None)


def test_hover_holds_robots_and_headings_are_refused_in_the_plane():
    sc = Scenario(map="open", robots=2, t_max=3.0)
    sim = build_simulation(sc)
    sim.policy = _Steer(face=False)
    r = sim.run(seed=0)
    np.testing.assert_array_equal(r.trajectories[:, 0], np.repeat(r.trajectories[:1, 0], len(r.t), axis=0))
    assert r.trajectories[-1, 1, 0] > r.trajectories[0, 1, 0]  # the other one moved along +x
    sim.policy = _Steer(face=True)
    with pytest.raises(StrategyError, match="face_yaw steers a MAV's sensor in 3-D"):
        sim.run(seed=0)
    occ = np.zeros((6, 12, 12), bool)
    occ[0] = True
    space = SpaceSimulation(VoxelWorld(occ, 0.5, "box", floor=0.5), 2, _Steer(face=True), SimConfig(t_max=2.0))
    r = space.run(seed=0)
    np.testing.assert_array_equal(r.trajectories[:, 0], np.repeat(r.trajectories[:1, 0], len(r.t), axis=0))
    assert abs(r.yaw[-1, 0] - 0.5) < 1e-9  # turned to the heading asked for (90 deg/s: well within 2 s)


@given(st.integers(1, 30), st.integers(1, 30), st.integers(1, 6), st.integers(0, 2**32 - 1))
def test_the_general_frontier_targets_kernel_is_the_planar_one_in_the_plane(h, w, spacing, seed):
    rng = np.random.default_rng(seed)
    cells = np.flatnonzero(rng.random(h * w) < rng.random()).astype(np.int32)
    rng.shuffle(cells)
    np.testing.assert_array_equal(_frontier_targets(cells, h, w, spacing),
                                  _frontier_targets_nd(cells.astype(np.int64), np.array([h, w]), spacing))


def test_frontier_targets_in_space_split_by_pieces_and_cubes():
    b = BeliefMap((6, 8, 8), band=(0, 5))
    b.known[:] = 1
    b.known[1:5, 1:7, 1:7] = -1
    b.known[2, 2:6, 2:6] = 0  # a floor of 4 x 4 free voxels, all frontier (unknown above and below)
    b.known[4, 6, 6] = 0      # and a lone free voxel apart from it (not touching the floor)
    b.mark_changed(np.arange(b.known.size))
    assert b.n_frontier == 17
    t = frontier_targets(b, 2)  # the floor cut into 4 squares of 2 x 2, and the lone voxel
    assert len(t) == 5 and b.frontier_at(t).all()
    assert len(frontier_targets(b, 8)) == 2  # one piece each


def test_an_unknown_3d_parameter_is_refused_in_one_line(tmp_path, capsys):
    from troopers.cli import main

    for setting, says in (("colour=red", "strategy 'troopers' has no parameter 'colour'"),
                          ("view_poses=true", "3-D runs plan plain shortest paths so far")):
        assert main(["run", "--map", CITY, "--strategy", "troopers", "--set", setting, "--t-max", "5",
                     "--out", str(tmp_path / "r")]) == 2
        err = capsys.readouterr().err
        assert says in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
        assert not (tmp_path / "r").exists()
    # the 3-D leaders take the plane's parameters, with their own r_lead first
    assert troopers.policies.strategy_parameters("leader", 3) == ["r_lead"] + [
        p for p in troopers.policies.strategy_parameters("leader") if p != "r_lead"]


@pytest.mark.parametrize("strategy", ["utility", "random", "nearest", "troopers"])
def test_the_planned_strategies_explore_a_city_with_cones(strategy):
    """The planar planned strategies in 3-D: their MAVs turn their cones to a target not yet
    resolved and pass it over if it stays unresolved, so the run completes."""
    sc = Scenario(t_max=400.0, seed=3).with_overrides({"map": "gen:city:1:nx=32:ny=32:nz=10", "strategy": strategy,
                                                       "robots": 3, "sensor": "cone:90x60"})
    r = run_scenario(sc)
    assert r.termination == "complete" and r.summary["explored_fraction"] == 1.0
    assert r.summary["wall_contacts"] == 0


def test_clearance_is_refused_in_3d_before_the_run(tmp_path, capsys):
    from troopers.cli import main

    assert main(["run", "--map", CITY, "--strategy", "nearest", "--set", "clearance=0.4", "--t-max", "5",
                 "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert "plain shortest paths" in err and "Traceback" not in err
    assert not (tmp_path / "r").exists()


def _walls_reference(truth: np.ndarray, p0: np.ndarray, p1: np.ndarray) -> int:
    """Walls crossed, from every boundary the segment crosses (parameters sorted), the cell at the
    middle of each piece: an exact count away from ties."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    ts = [0.0, 1.0]
    for a in range(len(p0)):
        lo, hi = sorted((p0[a], p1[a]))
        for b in range(int(np.floor(lo)) + 1, int(np.floor(hi)) + 1):
            ts.append((b - p0[a]) / (p1[a] - p0[a]))
    ts = np.unique(ts)
    walls, inside = 0, False
    size = truth.shape[::-1]
    for t in 0.5 * (ts[:-1] + ts[1:]):
        c = np.floor(p0 + t * (p1 - p0)).astype(int)
        occupied = bool((c < 0).any() or (c >= size).any() or truth[tuple(c[::-1])])
        walls += occupied and not inside
        inside = occupied
    return walls


@given(st.integers(2, 3), st.integers(0, 2**32 - 1))
def test_the_walls_crossed_are_those_of_an_exact_reference_in_both_dimensions(d, seed):
    from troopers.team import pairwise_walls, walls_crossed

    rng = np.random.default_rng(seed)
    shape = tuple(rng.integers(2, 9, d))
    truth = (rng.random(shape) < 0.3).astype(np.int8)
    size = np.array(shape[::-1], float)
    pts = rng.random((4, d)) * size
    for i in range(4):
        for j in range(4):
            assert walls_crossed(truth, pts[i], pts[j]) == _walls_reference(truth, pts[i], pts[j])
    w = pairwise_walls(truth, pts)
    assert (w == w.T).all() and all(w[i, j] == _walls_reference(truth, pts[i], pts[j]) for i in range(4) for j in range(4) if i != j)
    within = float(rng.uniform(0, 6))  # pairs farther apart are not asked for: 0
    near = pairwise_walls(truth, pts, within)
    apart = np.linalg.norm(pts[:, None] - pts[None], axis=-1) > within
    assert (near[apart] == 0).all() and (near[~apart] == w[~apart]).all()


def test_the_multiwall_radio_in_a_city_links_what_a_direct_path_loss_computation_links():
    """3-D runs take the multi-wall radio: at every step the recorded links are the pairs whose
    received power (log-distance loss, a loss per building crossed, shadowing) is above the
    sensitivity, computed here directly; buildings cut links the disc radio keeps."""
    from troopers.team import received_power

    sc = Scenario(t_max=30.0, seed=4).with_overrides({"map": "gen:city:3:nx=96:ny=96:nz=32", "robots": 5,
                                                      "radio": "multiwall", "comm_range": 40.0,
                                                      "radio_wall_loss": 30.0, "radio_shadowing": 2.0})
    sim = build_simulation(sc)
    cut = 0

    def check(s):
        nonlocal cut
        n = s.n_robots
        p = s.pos_m
        walls = np.array([[_walls_reference(s.truth, s.pos[i], s.pos[j]) if i != j else 0 for j in range(n)]
                          for i in range(n)])
        d = np.linalg.norm(p[:, None] - p[None], axis=-1)
        ok = received_power(d, walls, s.config, s._shadowing) >= s.config.radio_sensitivity
        expect = [[i, j] for i in range(n) for j in range(i + 1, n)
                  if ok[i, j] and d[i, j] <= s.config.comm_range and s.labels[i] >= 0 and s.labels[i] == s.labels[j]]
        assert s.links().tolist() == expect
        cut += int(((d <= s.config.comm_range) & ~ok & (walls > 0)).sum())

    sim.run(seed=sc.seed, on_step=check)
    assert cut > 0  # some pair in range was cut by the buildings between them


@pytest.mark.parametrize("dimension", [2, 3])
@pytest.mark.parametrize("strategy", ["leader", "field", "nearest", "utility", "random", "troopers"])
def test_every_builtin_strategy_gives_the_same_kind_of_result_in_both_dimensions(strategy, dimension):
    """The invariants of a run, whatever the world: positions of d columns every step, knowledge
    that only grows, no move into a wall or a building, roles only from strategies that give them,
    the same run from the same seed."""
    sc = Scenario(t_max=12.0, seed=5).with_overrides({"map": "paper-fig3" if dimension == 2 else CITY,
                                                      "strategy": strategy, "robots": 3})
    a, b = run_scenario(sc), run_scenario(sc)
    steps = a.summary["steps"]
    assert a.trajectories.shape == (steps + 1, 3, dimension) and a.yaw.shape == (steps + 1, 3)
    assert a.pitch is None if dimension == 2 else a.pitch.shape == (steps + 1, 3)  # (no pitch kept in the plane)
    assert (np.diff(a.explored) >= -1e-12).all() and 0.0 < a.explored[-1] <= 1.0
    assert a.summary["wall_contacts"] == 0
    assert (a.roles.max() > 0) == (strategy in ("leader", "troopers"))
    assert a.trajectories_csv() == b.trajectories_csv()


@given(st.integers(2, 3), st.integers(0, 2**32 - 1))
def test_robots_see_each_other_where_the_segment_test_finds_nothing_in_both_dimensions(d, seed):
    from troopers.segment import EPS_MOVE, segment_free, segment_free3
    from troopers.team import pairwise_line_of_sight

    rng = np.random.default_rng(seed)
    shape = tuple(int(v) for v in rng.integers(2, 9, d))
    truth = (rng.random(shape) < 0.25).astype(np.int8)
    pts = rng.random((4, d)) * np.array(shape[::-1], float)
    seen = pairwise_line_of_sight(truth, pts)
    for i in range(4):
        for j in range(4):
            if i != j:
                free = segment_free(truth, *pts[i], *pts[j], EPS_MOVE) if d == 2 else \
                    segment_free3(truth, 0, shape[0] - 1, *pts[i], *pts[j], EPS_MOVE)
                assert seen[i, j] == free
