"""Robots with a heading: cone sensors and unicycle kinematics through the whole loop.

Every strategy runs with a 90 degree cone on holonomic robots and with a 180 degree cone on
unicycles; the invariants of the planar core hold (no robot in a wall, knowledge monotone, the
speed cap), headings turn no faster than the turn rate, unicycles move only along their heading,
and what the team knows is exactly what the brute-force cone oracle sees from the recorded poses.
"""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from troopers.cli import main
from troopers.errors import ScenarioError
from troopers.maps import builtin_map
from troopers.params import SimConfig, parse_sensor, sensor_spec
from troopers.policies import make_policy
from troopers.scenario import Scenario, build_simulation, parse_scenario, run_scenario
from troopers.sensing import visible_cells_oracle
from troopers.sim import Simulation
from troopers.team import Deployment

STRATEGIES = ("leader", "field", "nearest", "utility", "random")
ROBOTS = (("cone:90", "holonomic"), ("cone:180", "unicycle"))


def _wrap(a: np.ndarray) -> np.ndarray:
    return np.arctan2(np.sin(a), np.cos(a))


@pytest.mark.parametrize("sensor, kinematics", ROBOTS)
@pytest.mark.parametrize("strategy", STRATEGIES)
def test_every_strategy_runs_with_headings_and_keeps_the_invariants(strategy, sensor, kinematics):
    sc = Scenario(map="paper-fig3", strategy=strategy, robots=3, sensor=sensor, kinematics=kinematics, t_max=40.0)
    r = run_scenario(sc)
    grid = r.grid
    cells = np.floor(grid.to_cell_coords(r.trajectories.reshape(-1, 2))).astype(int)
    assert not grid.occupied[cells[:, 1], cells[:, 0]].any()  # no robot ever in a wall
    assert np.all(np.diff(r.explored) >= 0) and 0 < r.explored[-1] <= 1
    assert r.summary["sensor"] == sensor and r.summary["kinematics"] == kinematics
    heading = r.yaw
    assert heading.shape == r.roles.shape and np.all(np.abs(heading) <= math.pi + 1e-12)
    turn = np.abs(_wrap(np.diff(heading, axis=0)))
    assert turn.max() <= math.radians(SimConfig.turn_rate) * sc.dt + 1e-9  # the turn-rate limit
    step = np.diff(r.trajectories, axis=0)
    speed = np.hypot(step[..., 0], step[..., 1]) / sc.dt
    assert speed.max() <= SimConfig.v_max + 1e-9
    if kinematics == "unicycle":  # it moves along its heading, as it was before or after the step's turn
        length = np.maximum(np.hypot(step[..., 0], step[..., 1]), 1e-12)

        def off_heading(h: np.ndarray) -> np.ndarray:
            return np.abs(step[..., 0] * np.sin(h) - step[..., 1] * np.cos(h)) / length

        aligned = np.minimum(off_heading(heading[:-1]), off_heading(heading[1:]))[speed > 1e-6] < 1e-6
        # a force-driven unicycle always; a path follower but in the steps where it turns a corner of
        # its path (it drives along two headings then), which are few
        assert aligned.all() if strategy == "field" else aligned.mean() > 0.9
    if strategy in ("leader", "nearest", "utility"):
        assert r.summary["wall_contacts"] == 0


@pytest.mark.parametrize("fov, kinematics", [(90.0, "holonomic"), (180.0, "unicycle")])
def test_the_team_knows_exactly_what_the_cone_oracle_sees_from_every_recorded_pose(fov, kinematics):
    grid = builtin_map("paper-fig2")
    cfg = SimConfig(sensor_range=2.0, t_max=30.0, sensor=f"cone:{fov:g}", kinematics=kinematics)
    sim = Simulation(grid, Deployment(((1.0, 1.0),), robots=3), make_policy("leader"), cfg)
    sim.run(seed=2)
    s = sim.series
    truth = grid.occupied.astype(np.int8)
    seen = np.zeros(grid.shape, bool)
    radius = cfg.sensor_range / grid.resolution
    for k in range(s._n):  # the scans happen at the recorded poses (after each step's motion)
        for i in range(sim.n_robots):
            x, y = s.cells[k, i]
            seen |= visible_cells_oracle(truth, x, y, radius, s.yaw[k, i], math.radians(fov) / 2)
    assert np.array_equal(sim.beliefs[0].known >= 0, seen)


def test_the_leader_completes_the_papers_scene_with_a_90_degree_cone_on_unicycles():
    """A known answer on one scene and seed (docs/headings.md measures the paper's claims over 10 seeds)."""
    r = run_scenario(Scenario(map="paper-fig3", robots=3, sensor="cone:90", kinematics="unicycle", t_max=300.0))
    assert r.summary["termination"] == "complete"


def test_a_cone_explores_more_slowly_than_the_omnidirectional_sensor():
    omni = run_scenario(Scenario(map="paper-fig3", robots=3, t_max=300.0))
    cone = run_scenario(Scenario(map="paper-fig3", robots=3, sensor="cone:90", t_max=300.0))
    assert omni.summary["termination"] == cone.summary["termination"] == "complete"
    assert cone.summary["t_99"] > omni.summary["t_99"]


def test_sensor_specs_read_back():
    assert parse_sensor("omni") == 360.0 and parse_sensor(" cone:90 ") == 90.0
    assert sensor_spec(360.0) == "omni" and sensor_spec(90.0) == "cone:90" and parse_sensor(sensor_spec(37.5)) == 37.5
    for bad in ("cone", "cone:", "cone:0", "cone:361", "cone:x", "laser", "omni:90", 90):
        with pytest.raises(ScenarioError, match="sensor"):
            parse_sensor(bad)


def test_a_scenario_file_sets_the_sensor_and_the_kinematics(tmp_path):
    text = '[map]\nsource = "open"\n[team]\nrobots = 2\nsensor = "cone:120"\nkinematics = "unicycle"\nturn_rate = 45.0\n'
    sc = parse_scenario(tomllib.loads(text), "s.toml", tmp_path)
    cfg = build_simulation(sc).config
    assert (cfg.sensor_fov, cfg.kinematics, cfg.turn_rate) == (120.0, "unicycle", 45.0)
    for line, key in (('sensor = "cone:500"', "team.sensor"), ('kinematics = "legs"', "team.kinematics"),
                      ("turn_rate = -1.0", "team.turn_rate"), ("turn_rate = 0", "team.turn_rate")):
        with pytest.raises(ScenarioError, match=key.replace(".", r"\.")):
            parse_scenario(tomllib.loads(f'[map]\nsource = "open"\n[team]\n{line}\n'), "s.toml", tmp_path)


@pytest.mark.parametrize("args, says", [(["--sensor", "cone:abc"], "not a number"),
                                        (["--kinematics", "tracked"], "holonomic, unicycle"),
                                        (["--turn-rate", "-5"], "turn_rate")])
def test_bad_robot_options_exit_2_naming_the_problem(tmp_path, capsys, args, says):
    assert main(["run", "--map", "open", "--out", str(tmp_path / "r"), "--quiet", *args]) == 2
    assert says in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_trajectories_carry_the_headings_in_degrees(tmp_path):
    r = run_scenario(Scenario(map="open", robots=2, sensor="cone:90", t_max=3.0))
    rows = r.trajectories_csv().splitlines()
    assert rows[0].endswith(",heading_deg")
    last = rows[-1].split(",")
    assert float(last[-1]) == pytest.approx(math.degrees(r.yaw[-1, 1]), abs=0.01)
