"""The episode loop: invariants, termination, determinism, bad starts, the real maps."""

from __future__ import annotations

import numpy as np
import pytest

from troopers import Scenario
from troopers.errors import ScenarioError, StartPositionError
from troopers.grid import Grid
from troopers.maps import builtin_map, load_map
from troopers.policies import make_policy
from troopers.scenario import build_simulation
from troopers.sim import SimConfig, Simulation
from troopers.team import Deployment


def two_rooms() -> Grid:
    occ = np.zeros((60, 100), bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[:, 50] = True
    occ[25:35, 50] = False  # a door
    occ[10:50, 75] = True
    return Grid(occ, 0.05, name="two-rooms")


def test_timeout_and_reasons():
    r = Simulation(two_rooms(), Deployment(((0.5, 0.5),), robots=1), make_policy("nearest"),
                   SimConfig(t_max=3.0)).run(seed=0)
    assert r.termination == "timeout" and r.sim_time == pytest.approx(3.0) and r.t_complete is None


@pytest.mark.parametrize("start, match", [((2.51, 0.5), "inside a wall"), ((50.0, 1.0), "outside the map")])
def test_bad_starts_are_rejected_with_a_clear_message(start, match):
    sim = Simulation(two_rooms(), Deployment((start,), robots=2), make_policy("nearest"))
    with pytest.raises(StartPositionError, match=match):
        sim.reset(0)


@pytest.mark.parametrize("key", ["sensor_range", "dt", "t_max", "stall_time", "comm_range"])
def test_non_positive_settings_are_rejected(key):
    with pytest.raises(ScenarioError, match=key):
        SimConfig(**{key: -1.0})


def test_overlap_rate_counts_redundant_sensing():
    grid = builtin_map("open")
    one = Simulation(grid, Deployment(((1.0, 1.0),), robots=1), make_policy("nearest")).run(seed=0)
    assert one.overlap_rate == pytest.approx(0.0)
    two = Simulation(grid, Deployment(((1.0, 1.0),), robots=2), make_policy("nearest")).run(seed=0)
    assert two.overlap_rate > 0.0


REAL = {"dungeon-easy-1": (26.03, 20.38), "dungeon-medium-2": (25.23, 20.38), "dungeon-complex-1": (3.62, 8.38)}


@pytest.mark.slow  # real maps
@pytest.mark.parametrize("name", sorted(REAL))
def test_nearest_completes_real_maps(shared_maps, name):
    grid = load_map(str(shared_maps / f"{name}.yaml"))
    sim = Simulation(grid, Deployment((REAL[name],), robots=3), make_policy("nearest"),
                     SimConfig(sensor_range=2.5, t_max=1500.0))
    r = sim.run(seed=1)
    assert r.termination == "complete"
    assert r.explored_fraction >= 0.99
    assert r.wall_contacts == 0


def test_the_per_step_history_costs_a_fixed_number_of_bytes_per_step():
    sim = build_simulation(Scenario(map="paper-fig6", robots=3, strategy="field", t_max=300.0, stall_time=1000.0, seed=2))
    r = sim.run(seed=2)
    s = sim.series
    held = sum(a.nbytes for a in (s._t, s._explored, s._pos, s._roles, s._driven))
    assert r.steps + 1 == len(s.t) == 3001 and held <= 2 * len(s.t) * (25 * 3 + 16)  # arrays that double
    assert (r.trajectories == s.positions).all() and (r.t == s.t).all()


def test_walls_are_counted_along_a_segment():
    from troopers.team import pairwise_walls, walls_crossed

    truth = np.zeros((10, 20), np.int8)
    truth[:, 5:7] = 1  # one wall two cells thick
    truth[:, 12] = 1
    assert walls_crossed(truth, (1.5, 1.5), (18.5, 1.5)) == 2 and walls_crossed(truth, (1.5, 1.5), (4.5, 8.5)) == 0
    assert walls_crossed(truth, (18.5, 1.5), (1.5, 9.5)) == 2  # either way
    assert pairwise_walls(truth, np.array([[1.5, 1.5], [9.5, 5.5], [18.5, 2.5]])).tolist() == [[0, 1, 2], [1, 0, 1],
                                                                                              [2, 1, 0]]


def test_the_multiwall_radio_links_by_received_power():
    """Two robots 8 m apart in the open are linked (0 dBm - 40 dB - 18.1 dB = -58 dBm); a
    sensitivity above that cuts the link, and the team splits into two sub-teams."""
    from troopers.team import received_power

    starts = ((1.0, 1.0), (9.0, 1.0))
    linked = build_simulation(Scenario(map="open", robots=2, starts=starts, radio="multiwall", t_max=1.0))
    linked.reset(0)
    linked.step()
    assert received_power(np.array([8.0]), np.array([0]), linked.config)[0] == pytest.approx(-58.06, abs=0.01)
    assert len(linked.beliefs) == 1
    cut = build_simulation(Scenario(map="open", robots=2, starts=starts, radio="multiwall",
                                    radio_sensitivity=-55.0, t_max=1.0))
    cut.reset(0)
    cut.step()
    assert len(cut.beliefs) == 2 and cut.team_of.tolist() == [0, 1]


def test_the_disc_radio_is_the_default_and_3d_takes_multiwall():
    assert Scenario().radio == "disc"
    assert Scenario(map="gen:city:1:nx=40:ny=40:nz=12", radio="multiwall").radio == "multiwall"  # (tests/test_one_view.py)


def test_the_links_of_a_step_are_those_the_radio_drew():
    """``sim.links()`` is the step's record: links within range that worked, so with random link
    loss some steps have fewer than the pairs within range, and each link joins one sub-team."""
    from troopers.team import radio_links

    sim = build_simulation(Scenario(map="open", robots=4, comm_range=6.0, link_loss=0.5, t_max=3.0))
    sim.reset(0)
    fewer = 0
    while not sim.step():
        links = sim.links()
        in_range = radio_links(sim.xy_world, np.zeros(4, np.int64), 6.0)
        assert {tuple(p) for p in links.tolist()} <= {tuple(p) for p in in_range.tolist()}
        assert all(sim.labels[i] == sim.labels[j] for i, j in links)
        fewer += len(links) < len(in_range)
    assert fewer > 0
