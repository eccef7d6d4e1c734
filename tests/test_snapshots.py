"""Run records: the scenario in manifest.json reads back; snapshots are bounded, monotone and
replays reproduce the recorded run or say why not."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from troopers import Scenario
from troopers.errors import ReplayError, ScenarioError
from troopers.maps import generate, write_ros_map
from troopers.scenario import build_simulation, read_manifest, scenario_from_dict, scenario_to_dict
from troopers.snapshots import Recorder, replay_run

SC = Scenario(map="open", robots=2, t_max=25.0, seed=3)


def record(run_dir, sc: Scenario) -> None:
    """What `troopers run` leaves: summary.json, coverage.csv and the scenario in manifest.json."""
    build_simulation(sc).run(seed=sc.seed).save(run_dir)
    (run_dir / "manifest.json").write_text(json.dumps({"scenario": scenario_to_dict(sc)}))


def test_scenario_round_trip_with_every_kind_of_value():
    sc = Scenario(map="office", robots=3, starts=((1.0, 1.0), (1.5, 1.0), (1.0, 1.5)), comm_range=math.inf,
                  losses=((1, 12.5),), params=(("r_lead", 4.0),), link_loss=0.1, seed=9)
    back = scenario_from_dict(json.loads(json.dumps(scenario_to_dict(sc))), "m.json")
    assert back == sc and back.source == "m.json"


def test_map_file_is_recorded_by_absolute_path(tmp_path, monkeypatch):
    write_ros_map(generate("rooms", 1), tmp_path / "rooms.yaml")
    monkeypatch.chdir(tmp_path)
    data = scenario_to_dict(Scenario(map="rooms.yaml", starts=()))
    assert data["map"] == str(tmp_path / "rooms.yaml")


@pytest.mark.parametrize("text, message", [
    ("{not json", "not valid JSON"),
    ("[1, 2]", "no 'scenario' entry"),
    ('{"scenario": {"robots": 2, "speed": 3}}', "unknown scenario key speed"),
    ('{"scenario": {"robots": "two"}}', "team.robots = 'two'"),
    ('{"scenario": {"sensor_range": "nan"}}', "sensor_range"),
    ('{"scenario": 5}', "must be a JSON object"),
])
def test_bad_manifests_name_the_problem(tmp_path, text, message):
    path = tmp_path / "manifest.json"
    path.write_text(text)
    with pytest.raises(ScenarioError, match=message) as err:
        read_manifest(path)
    assert str(path) in str(err.value)


def test_recorder_keeps_few_monotone_frames_that_add_up_to_the_final_map():
    rec = Recorder(max_frames=6)
    result = build_simulation(SC).run(seed=SC.seed, on_step=rec)
    snaps = rec.finish(result)
    assert 3 <= len(snaps) <= 7 and rec.every > 1
    assert snaps.steps == sorted(set(snaps.steps)) and snaps.steps[-1] == result.steps
    assert snaps.steps[0] == 0 and len(snaps.cells[0]) > 0  # the frame of t = 0: the first scan, kept by thinning
    cells = np.concatenate(snaps.cells)
    assert len(cells) == len(np.unique(cells))  # every cell enters one delta: memory bounded by the map
    previous = None
    for known in snaps.beliefs():
        if previous is not None:
            assert ((previous >= 0) <= (known >= 0)).all()  # knowledge only grows
        previous = known.copy()
    assert (previous == result.belief).all()


def test_replay_reproduces_the_run(tmp_path, monkeypatch):
    write_ros_map(generate("rooms", 2), tmp_path / "rooms.yaml")
    monkeypatch.chdir(tmp_path)
    sc = SC.replace(map="rooms.yaml", starts=(), strategy="leader")
    record(tmp_path / "run", sc)
    monkeypatch.chdir(tmp_path / "run")  # the replay works from another folder
    result, snaps = replay_run(tmp_path / "run", max_frames=10)
    recorded = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert result.steps == recorded["steps"] and result.explored_fraction == recorded["explored_fraction"]
    assert 8 <= len(snaps) <= 10 and snaps.steps[-1] == result.steps


def test_replay_refuses_a_run_it_does_not_reproduce(tmp_path):
    record(tmp_path, SC)
    summary = json.loads((tmp_path / "summary.json").read_text())
    summary["steps"] += 1
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    manifest["versions"] = {"numpy": "0.0.1"}
    (tmp_path / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(ReplayError, match=r"does not reproduce.*steps.*numpy 0\.0\.1 ->"):
        replay_run(tmp_path)


def test_replay_needs_a_run_folder(tmp_path):
    with pytest.raises(ReplayError, match="not a folder"):
        replay_run(tmp_path / "missing")
    with pytest.raises(ScenarioError, match="manifest.json: manifest file not found"):
        replay_run(tmp_path)
    (tmp_path / "manifest.json").write_text(json.dumps({"scenario": scenario_to_dict(SC)}))
    with pytest.raises(ReplayError, match="summary.json: not found"):
        replay_run(tmp_path)


def test_t0_is_seen_by_callbacks_and_row_0_holds_the_first_decision():
    """``on_step`` sees the state at t = 0; the series' first row takes the roles the strategy
    gave at t = 0 (the leader of the paper's hierarchy, robot 0), not the empty ones before it."""
    seen = []
    sim = build_simulation(Scenario(map="open", robots=3, strategy="leader", t_max=3.0))
    result = sim.run(seed=0, on_step=lambda s: seen.append((s.steps, s.roles.copy())))
    assert seen[0][0] == 0 and not seen[0][1].any()  # before the first decision: no roles yet
    assert [k for k, _ in seen] == list(range(result.steps))
    assert result.roles[0].tolist() == [1, 0, 0] == result.roles[1].tolist()
