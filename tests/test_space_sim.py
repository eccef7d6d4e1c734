"""The MAV loop on small scenes: invariants, oracles, the paper's leader completing, bad input."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from troopers.belief import frontier_mask
from troopers.errors import ScenarioError, StartPositionError
from troopers.metrics import Result
from troopers.params import SimConfig
from troopers.policies import make_policy
from troopers.space import VoxelWorld, city
from troopers.space.planning import Planner3D
from troopers.space.sim import SpaceSimulation
from troopers.space.strategies import STRATEGIES


@pytest.fixture(scope="module")
def small_city() -> VoxelWorld:
    return city(3, nx=48, ny=48, nz=16, resolution=1.0)


def _cfg(**kw) -> SimConfig:
    base = dict(sensor_range=8.0, dt=0.2, t_max=60.0, stall_time=10.0)
    base.update(kw)
    return SimConfig(**base)


class _Watch:
    """Checks the invariants after every step."""

    def __init__(self, sim: SpaceSimulation):
        self.sim = sim
        self.last_fraction = sim.explored_fraction
        self.known = [b.known.copy() for b in sim.beliefs]
        self.steps = 0

    def __call__(self, sim: SpaceSimulation) -> None:
        w = sim.world
        k_lo, k_hi = w.band
        assert np.isfinite(sim.pos).all()
        v = np.floor(sim.pos).astype(int)
        for i in np.flatnonzero(sim.active):
            x, y, z = v[i]
            assert w.inside(x, y, z) and k_lo <= z <= k_hi, (i, sim.pos[i])
            assert not w.occupied[z, y, x], (i, sim.pos[i])
        f = sim.explored_fraction
        assert 0.0 <= f <= 1.0 and f >= self.last_fraction - 1e-15
        self.last_fraction = f
        if len(sim.beliefs) == len(self.known) == 1:  # knowledge monotone, and true where known
            now = sim.beliefs[0].known
            before = self.known[0]
            assert np.array_equal(now[before >= 0], before[before >= 0])
            self.known = [now.copy()]
        self.steps += 1


@pytest.mark.parametrize("strategy", sorted(STRATEGIES))
def test_invariants_hold_every_step(small_city, strategy):
    sim = SpaceSimulation(small_city, 4, strategy, _cfg(t_max=40.0), sensor=(90, 60))
    sim.reset(2)
    watch = _Watch(sim)
    while not sim.step():
        watch(sim)
    watch(sim)
    b = sim.beliefs[0]
    known = b.known
    seen = known >= 0
    assert np.array_equal(known[seen], small_city.truth[seen])  # what is known is the truth
    np.testing.assert_array_equal(b.frontier_map(), frontier_mask(known, small_city.band))
    assert sim.n_explored == int((seen & sim._reach).sum())  # the explored count, recounted
    r = sim.result()
    assert r.is_finite() and r.summary["wall_contacts"] == 0
    assert r.trajectories.shape == (sim.steps + 1, 4, 3)


def test_leader_completes_a_small_city(small_city):
    sim = SpaceSimulation(small_city, 6, "leader", _cfg(t_max=400.0), sensor=(90, 60))
    r = sim.run(seed=0)
    s = r.summary
    assert s["termination"] == "complete" and s["explored_fraction"] == 1.0
    assert s["t_50"] <= s["t_90"] <= s["t_99"] <= s["t_complete"]
    assert s["leaders_max"] >= 1 and s["wall_contacts"] == 0
    # complete means: no frontier voxel reachable from any MAV in the team's belief
    b = sim.beliefs[0]
    assert not Planner3D(small_city.shape).any_reachable_frontier(b, sim.pos)


def test_same_seed_same_run(small_city):
    runs = [SpaceSimulation(small_city, 3, "leader", _cfg(t_max=20.0)).run(seed=4) for _ in range(2)]
    a, b = (dict(r.summary, wall_clock_s=0) for r in runs)
    assert a == b
    np.testing.assert_array_equal(runs[0].trajectories, runs[1].trajectories)
    np.testing.assert_array_equal(runs[0].yaw, runs[1].yaw)


def test_sub_teams_split_and_merge_and_losses(small_city):
    cfg = _cfg(t_max=30.0, comm_range=25.0, losses=((2, 5.0),))
    sim = SpaceSimulation(small_city, 3, make_policy("nearest", 3), cfg, spread=3.0)
    sim.reset(1)
    teams_seen = set()
    while not sim.step():
        teams_seen.add(len(sim.beliefs))
        if sim.t >= 5.0 + cfg.dt - 1e-9:  # lost as the step at t = 5 s began
            assert sim.labels[2] == -1
    assert max(teams_seen) >= 1
    assert not sim.active[2] and any(e["kind"] == "lost" for e in sim.events)
    everyone = SpaceSimulation(small_city, 2, "field", _cfg(t_max=10.0, losses=((0, 1.0), (1, 1.0)))).run(0)
    assert everyone.summary["termination"] == "failed"


def test_one_mav_on_a_closed_box_completes():
    occ = np.zeros((6, 10, 10), bool)
    occ[0] = True
    w = VoxelWorld(occ, 0.5, "box", floor=0.5)
    for strategy in ("leader", "nearest"):
        r = SpaceSimulation(w, 1, strategy, _cfg(sensor_range=3.0, dt=0.1)).run(seed=0)
        assert r.summary["termination"] == "complete" and r.summary["explored_fraction"] == 1.0


def test_result_files(small_city, tmp_path):
    r = SpaceSimulation(small_city, 2, "leader", _cfg(t_max=4.0)).run(seed=0)
    assert isinstance(r, Result) and r.trajectories.shape[2] == 3 and r.t_90 is None and r.summary["dimension"] == 3
    for key in ("termination", "sim_time", "explored_fraction", "t_50", "t_90",
                "t_99", "path_length_total", "path_length", "overlap_rate", "wall_contacts", "role_changes",
                "leaders_max", "wall_clock_s", "steps"):
        assert key in r.summary, key
    out = r.save(tmp_path / "run")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["robots"] == 2 and summary["sensor_fov_deg"] == [90.0, 60.0]
    rows = list(csv.DictReader((out / "trajectories.csv").open()))
    assert len(rows) == 2 * (r.summary["steps"] + 1)
    assert set(rows[0]) == {"t", "robot", "x", "y", "z", "yaw_deg", "pitch_deg", "role", "team"}
    assert math.isclose(float(rows[-1]["z"]), r.trajectories[-1, 1, 2], abs_tol=1e-4)
    cov = (out / "coverage.csv").read_text().splitlines()
    assert cov[0] == "t,explored_fraction" and len(cov) == r.summary["steps"] + 2


@pytest.mark.parametrize("sensor", [(0, 60), (361, 60), (90, 0), (90, 181), (float("nan"), 60), "cone", (90,)])
def test_bad_fov(small_city, sensor):
    with pytest.raises(ScenarioError, match="field of view|sensor"):
        SpaceSimulation(small_city, 2, "leader", _cfg(), sensor=sensor)


def test_bad_input(small_city):
    with pytest.raises(ScenarioError, match="sensor_range"):
        SimConfig(sensor_range=-1.0)
    inside = np.argwhere(small_city.occupied[3])[0]
    starts = np.array([[inside[1] + 0.5, inside[0] + 0.5, 3.5], [1.5, 1.5, 3.5]])
    with pytest.raises(StartPositionError, match="MAV 0.*inside a building"):
        SpaceSimulation(small_city, 2, "leader", _cfg(), starts=starts)
    box = VoxelWorld(np.zeros((8, 4, 4), bool), 1.0, "box", floor=2.0, ceiling=6.0)
    with pytest.raises(StartPositionError, match="flight band"):
        SpaceSimulation(box, 1, "leader", _cfg(), starts=np.array([[1.5, 1.5, 0.5]]))
    with pytest.raises(StartPositionError, match="shape"):
        SpaceSimulation(small_city, 3, "leader", _cfg(), starts=np.zeros((2, 3)))
    with pytest.raises(StartPositionError, match=">= 1"):
        SpaceSimulation(small_city, 0, "leader", _cfg())
    with pytest.raises(ScenarioError, match="unknown"):
        SpaceSimulation(small_city, 2, "nobody", _cfg())
    with pytest.raises(ScenarioError, match="rho0_obs"):
        make_policy("leader", 3, rho0_obs=7.0)
    with pytest.raises(ScenarioError, match="condition \\(8\\)"):
        make_policy("leader", 3, r_lead=5.0)
    with pytest.raises(ScenarioError, match="yaw_rate_deg"):
        SpaceSimulation(small_city, 2, "leader", _cfg(), yaw_rate_deg=-5)
    sim = SpaceSimulation(small_city, 2, "leader", _cfg(comm_range=5.0))
    with pytest.raises(ScenarioError, match="condition \\(9\\)"):
        sim.reset(0)
    with pytest.raises(ScenarioError, match="only 2 MAVs"):
        SpaceSimulation(small_city, 2, "leader", _cfg(losses=((5, 1.0),)))


def test_a_run_too_large_for_the_memory_limit_is_refused(small_city, monkeypatch):
    monkeypatch.setenv("TROOPERS_MAX_RUN_BYTES", str(10**5))
    with pytest.raises(ScenarioError, match="planner buffers|scene and belief"):
        SpaceSimulation(small_city, 2, "leader", _cfg())


def test_links_blocked_by_buildings_and_lost_at_random(small_city):
    cfg = _cfg(t_max=20.0, comm_range=30.0, walls_block_links=True, link_loss=0.3)
    sim = SpaceSimulation(small_city, 4, "leader", cfg, strategy_params={"r_lead": 15.0})
    sim.reset(3)
    watch = _Watch(sim)
    splits = 0
    while not sim.step():
        watch(sim)
        splits = max(splits, len(sim.beliefs))
        assert len(sim.beliefs) == int(sim.labels.max()) + 1  # one belief per sub-team
        for t, b in enumerate(sim.beliefs):  # every sub-team knows at least what its members stand in
            for i in np.flatnonzero(sim.team_of == t):
                x, y, z = np.floor(sim.pos[i]).astype(int)
                assert b.known[z, y, x] == 0
    assert splits >= 2  # a 30 % link loss splits four MAVs now and then
