"""The view a policy receives: read-only arrays, world units, and a planner service whose answers
do not depend on the queries before them."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from troopers import Scenario
from troopers.scenario import build_simulation
from troopers.view import Route

POLICIES = Path(__file__).resolve().parents[1] / "src" / "troopers" / "policies"


@pytest.fixture
def view():
    sim = build_simulation(Scenario(map="paper-fig3", robots=3, strategy="nearest", seed=1))
    sim.reset(1)
    for _ in range(30):
        sim.step()
    return sim.view


def test_every_array_of_the_view_is_read_only(view):
    b = view.belief_of(0)
    arrays = [view.xy, view.xy_cells, view.vel, view.active, view.roles, view.team, view.path_remaining,
              b.known, *[a for a in b.frontier_set if isinstance(a, np.ndarray)], view.sensed_robots()]
    for a in arrays:
        assert not a.flags.writeable
        with pytest.raises(ValueError):
            a[...] = 0
    assert np.allclose(view.xy, view.to_world(view.xy_cells))  # metres and cells name the same points


def test_routes_are_in_metres_and_end_at_the_targets_centre(view):
    route = view.planning.closest_frontier(0)
    assert isinstance(route, Route) and not route.waypoints.flags.writeable
    assert route.waypoints[-1] == pytest.approx(view.cell_centres([route.target])[0])
    assert view.belief_of(0).is_frontier(np.array([route.target // view.shape[1]]),
                                         np.array([route.target % view.shape[1]]))[0]
    assert route.length >= np.hypot(*(route.waypoints[-1] - route.waypoints[0])) - 1e-9


def test_answers_do_not_depend_on_earlier_queries(view):
    planning = view.planning
    cands = view.belief_of(0).frontier_cells()[::7]

    def ask():
        near = planning.closest_of(1, cands)
        far = planning.distances(2, cands)
        to = planning.route_to(0, int(cands[-1]))
        return near.target, near.distance, tuple(far), None if to is None else to.waypoints.tolist()

    first = ask()
    planning.distance_field(2)  # an unrelated search in between
    planning.closest_frontiers(np.arange(3))
    assert ask() == first
    d = planning.distances(1, cands)
    assert d[np.isfinite(d)].min() == pytest.approx(first[1])  # closest_of's distance is the shortest one
    assert planning.distances(1, cands, radius=first[1] + 1e-6)[list(cands).index(first[0])] == pytest.approx(first[1])


def test_sensed_robots_need_range_and_line_of_sight():
    sc = Scenario(map="paper-fig3", robots=2, strategy="field", starts=((3.0, 1.0), (3.0, 8.0)), sensor_range=2.5)
    sim = build_simulation(sc)
    sim.reset(0)
    assert not sim.view.sensed_robots().any()  # 7 m apart: out of range
    sim.xy[1] = sim.xy[0] + [20.0, 0.0]  # 1 m apart in open space
    sim.steps += 1  # a new step: the view recomputes
    assert sim.view.sensed_robots()[0, 1] and sim.view.sensed_robots()[1, 0]


def test_policies_do_not_import_the_simulator():
    for path in POLICIES.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                assert node.module not in ("sim", "troopers.sim"), f"{path.name} imports the simulator"
