"""3-D runs from the command line and from scenario files, and their clear errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from troopers.cli import main
from troopers.errors import ScenarioError
from troopers.scenario import Scenario, build_simulation, load_scenario
from troopers.space import city, save_voxels
from troopers.space.sim import SpaceSimulation

pytestmark = pytest.mark.slow  # the fast tier (pytest -m "not slow") leaves these out: CONTRIBUTING.md

SMALL = "gen:city:2:nx=40:ny=40:nz=12"


def test_a_city_runs_from_the_command_line_and_writes_its_files(tmp_path):
    out = tmp_path / "run"
    assert main(["run", "--map", SMALL, "--robots", "3", "--sensor", "cone:90", "--t-max", "8", "--out", str(out),
                 "--no-figures", "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["dimension"] == 3 and summary["robots"] == 3 and summary["sensor_fov_deg"] == [90.0, 60.0]
    assert summary["sensor_range"] == 10.0  # the 3-D default when none is given
    header = (out / "trajectories.csv").read_text().splitlines()[0]
    assert header == "t,robot,x,y,z,yaw_deg,pitch_deg,role,team"
    assert (out / "coverage.csv").exists()


def test_a_scenario_file_names_a_voxel_file_relative_to_itself(tmp_path):
    save_voxels(city(5, nx=40, ny=40, nz=12), tmp_path / "town.npz")
    (tmp_path / "s.toml").write_text('t_max = 5.0\n[map]\nsource = "town.npz"\n[team]\nrobots = 2\nstart = [2.0, 2.0]\n'
                                     'sensor_range = 6.0\nsensor = "cone:120x45"\n[strategy]\nname = "nearest"\n')
    sc = load_scenario(tmp_path / "s.toml")
    assert sc.is_3d
    sim = build_simulation(sc)
    assert isinstance(sim, SpaceSimulation) and (sim.h_fov, sim.v_fov) == (120.0, 45.0)
    r = sim.run(seed=sc.seed)
    start = r.trajectories[0]
    assert np.all(np.hypot(start[:, 0] - 2.0, start[:, 1] - 2.0) <= sim.spread + 1e-9)  # around [x, y] ...
    assert np.allclose(start[:, 2], start[0, 2], atol=sim.spread)  # ... at the default altitude


@pytest.mark.parametrize("change, says", [
    (dict(kinematics="unicycle"), "holonomic"), (dict(strategy="nobody"), "unknown"),
    (dict(sensor="cone:90x0"), "team.sensor"), (dict(starts=((1.0, 2.0, 3.0, 4.0),)), "team.start"),
    (dict(params=(("r_lead", -1.0),)), "r_lead")])
def test_what_a_3d_scenario_cannot_take_is_named(change, says):
    with pytest.raises(ScenarioError, match=says):
        Scenario(map=SMALL, **change)


@pytest.mark.parametrize("args, says", [(["--map", "gen:city:1:nx=3"], "nx"), (["--map", SMALL, "--rerun", "r.txt"], "must end in .rrd"),
                                        (["--map", SMALL, "--start", "1,1,500"], "outside the scene"),
                                        (["--map", "paper-fig3", "--start", "1,1,1"], "two numbers")])
def test_bad_3d_input_exits_2_with_nothing_written(tmp_path, capsys, args, says):
    assert main(["run", *args, "--t-max", "1", "--out", str(tmp_path / "r"), "--quiet"]) == 2
    assert says in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_a_3d_run_animates_and_records_for_foxglove(tmp_path):
    out, rec = tmp_path / "run", tmp_path / "run.mcap"
    assert main(["run", "--map", SMALL, "--robots", "2", "--t-max", "3", "--out", str(out), "--animate",
                 "--record", str(rec), "--quiet"]) == 0
    assert {"map.png", "map3d.png", "coverage.png", "animation.gif", "manifest.json"} <= {p.name for p in out.iterdir()}
    from mcap.reader import make_reader

    with open(rec, "rb") as f:
        topics = {c.topic for c in make_reader(f).get_summary().channels.values()}
    assert {"/mav_0/pose", "/mav_1/pose", "/belief/occupied", "/coverage"} <= topics


def test_maps_commands_generate_show_and_list_cities(tmp_path, capsys):
    npz, png = tmp_path / "town.npz", tmp_path / "town.png"
    assert main(["maps", "generate", "city", "--seed", "4", "--width", "30", "--height", "20", "--out", str(npz)]) == 0
    from troopers.space import load_scene

    world = load_scene(npz)
    assert world.shape[1:] == (40, 60) and np.array_equal(world.occupied, city(4, nx=60, ny=40).occupied)
    assert main(["maps", "show", str(npz), "--out", str(png)]) == 0 and png.stat().st_size > 1000
    assert main(["maps", "list"]) == 0 and "city" in capsys.readouterr().out
    assert main(["maps", "generate", "city", "--out", str(tmp_path / "town.yaml")]) == 2
    assert ".npz" in capsys.readouterr().err
    again = tmp_path / "again.npz"
    assert main(["maps", "convert", SMALL, str(again)]) == 0
    assert np.array_equal(load_scene(again).occupied, load_scene(SMALL).occupied)
    assert main(["maps", "convert", SMALL, str(tmp_path / "city.yaml")]) == 2
    assert ".npz" in capsys.readouterr().err and not (tmp_path / "city.yaml").exists()


def test_a_3d_summary_has_every_key_of_a_planar_one():
    """One Result: a sweep's rows, a tuning's objective and compare read the same keys in both dimensions."""
    flat = build_simulation(Scenario(map="open", t_max=1.0)).run(seed=0).summary
    space = build_simulation(Scenario(map=SMALL, sensor="cone:90", t_max=1.0)).run(seed=0).summary
    assert set(flat) <= set(space)
    assert (space["sensor"], space["kinematics"]) == ("cone:90", "holonomic")


def test_a_sweep_and_a_study_over_a_city_and_a_planar_map(tmp_path):
    from troopers.experiments import load_sweep, read_runs, run_sweep
    from troopers.tune.study import load_study

    (tmp_path / "sweep.toml").write_text(f'name = "mixed"\nseeds = 1\n[set]\nt_max = 2.0\n'
                                         f'[vary]\nmap.source = ["{SMALL}", "open"]\n')
    sweep = load_sweep(tmp_path / "sweep.toml")
    done = run_sweep(sweep, tmp_path / "out", figures=False)
    rows = read_runs(tmp_path / "out" / "runs.csv")
    assert (done.ran, done.errors) == (2, 0)
    assert sorted(r["sensor_range"] for r in rows) == [2.0, 10.0]  # each dimension's own default
    (tmp_path / "study.toml").write_text(f'name = "s"\ntrials = 1\n[set]\nt_max = 2.0\nstrategy.name = "field"\n'
                                         f'[params]\nk_att = {{low = 0.01, high = 0.1}}\n'
                                         f'[train]\nmaps = ["{SMALL}"]\n[test]\nmaps = ["gen:city:1:nx=3"]\n')
    with pytest.raises(ScenarioError, match=r"test.maps\[0\].*nx"):  # a bad scene is named when the study is read
        load_study(tmp_path / "study.toml")


def test_compare_runs_3d_strategies_on_the_same_seeds(tmp_path):
    from troopers.compare import compare

    sc = Scenario(map=SMALL, robots=2, sensor_range=6.0, sensor="cone:90", t_max=4.0)
    table = compare(sc, ["leader", "nearest"], range(2))
    assert [r["strategy"] for r in table.runs] == ["leader", "leader", "nearest", "nearest"]
    assert all(r["dimension"] == 3 for r in table.runs)


def test_a_scenario_file_with_a_3d_scene_takes_the_3d_sensor_range_unless_it_gives_one(tmp_path):
    """One default for the command line, the Python API and scenario files: 10 m in 3-D."""
    from troopers.scenario import scenario_toml
    from troopers.schema import SENSOR_RANGE_3D

    f = tmp_path / "city.toml"
    f.write_text(f'[map]\nsource = "{SMALL}"\n')
    sc = load_scenario(f)
    assert sc.sensor_range == SENSOR_RANGE_3D == Scenario().with_overrides({"map": SMALL}).sensor_range == Scenario(map=SMALL).sensor_range
    f.write_text(f'[map]\nsource = "{SMALL}"\n[team]\nsensor_range = 3.0\n')
    assert load_scenario(f).sensor_range == 3.0
    (tmp_path / "again.toml").write_text(scenario_toml(sc))
    assert load_scenario(tmp_path / "again.toml").sensor_range == SENSOR_RANGE_3D
    planar = tmp_path / "plane.toml"
    planar.write_text('[map]\nsource = "open"\n')
    assert load_scenario(planar).sensor_range == 2.0
