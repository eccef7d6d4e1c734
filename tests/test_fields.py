"""The troopers' potential field, equations (1)-(7), and its singularity guard."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from troopers.errors import ScenarioError
from troopers.fields import FieldParams, wall_clearance

from .conftest import field_force

RES = 0.05


def force_on(xy_m, known=None, frontier=(), params=FieldParams(), active=None, sight=None):
    known = np.zeros((200, 200), np.int8) if known is None else known
    return field_force(known, np.asarray(xy_m, float) / RES, [0], RES, params, frontier, active=active, sight=sight)[0]


def test_robot_repulsion_follows_equation_2():
    p = FieldParams(k_rep_rob=1.0, rho0_rob=1.5)
    f = force_on([(5.0, 5.0), (6.0, 5.0)], params=p)
    assert f == pytest.approx([-(1 / 1.0 - 1 / 1.5) / 1.0**2, 0.0])
    assert np.allclose(force_on([(5.0, 5.0), (6.6, 5.0)], params=p), 0.0)  # beyond rho0
    assert np.allclose(force_on([(5.0, 5.0), (5.5, 5.0)], params=p, active=np.array([True, False])), 0.0)


def test_robots_out_of_sight_repel_only_when_asked_to():
    pair = [(5.0, 5.0), (6.0, 5.0)]
    everyone = force_on(pair)
    assert everyone[0] < 0  # the default: every robot within rho0_rob repels
    assert np.allclose(force_on(pair, sight=[[False, False], [False, False]]), 0.0)  # not sensed
    assert force_on(pair, sight=[[False, True], [True, False]]) == pytest.approx(everyone)


def test_attraction_follows_equation_6():
    w = 200
    goal = (105 * w + 120,)  # cell centre at (6.025, 5.275) m
    q = np.array([5.0, 5.0])
    g = np.array([120.5, 105.5]) * RES
    rho = np.linalg.norm(g - q)
    f = force_on([tuple(q)], frontier=goal, params=FieldParams(k_att=1.0, f_att_max=100.0))
    assert f == pytest.approx(1.0 * (g - q) * rho**2)
    capped = force_on([tuple(q)], frontier=goal, params=FieldParams(k_att=50.0, f_att_max=10.0))
    assert np.linalg.norm(capped) == pytest.approx(10.0)
    uncapped = force_on([tuple(q)], frontier=goal, params=FieldParams(k_att=50.0, f_att_max=math.inf))
    assert uncapped == pytest.approx(50.0 * (g - q) * rho**2)  # the paper's eq. (6) as written


def test_damping_sign_as_printed_is_the_opposite_coefficient():
    assert FieldParams(nu=2.0).damping == 2.0
    assert FieldParams(nu=2.0, damping_as_printed=True).damping == -2.0


def test_closest_obstacle_point_repels_within_rho0_obs():
    known = np.zeros((200, 200), np.int8)
    known[:, 110] = 1  # a wall whose face is at x = 5.5 m
    p = FieldParams(k_rep_obs=0.3, rho0_obs=0.4)
    f = force_on([(5.3, 5.0)], known=known, params=p)
    rho = 0.2
    assert f == pytest.approx([-0.3 * (1 / rho - 1 / 0.4) / rho**2, 0.0])
    assert np.allclose(force_on([(5.0, 5.0)], known=known, params=p), 0.0)


def test_wall_clearance_is_the_distance_to_the_closest_occupied_cell():
    truth = np.zeros((40, 40), np.int8)
    truth[:, 30] = 1  # a wall whose face is at x = 30 cells = 1.5 m
    assert wall_clearance(truth, np.array([[10.5, 20.0], [26.0, 20.0]]), RES, 0.5) == pytest.approx(4 * RES)
    assert wall_clearance(truth, np.array([[20.0, 3.0]]), RES, 0.5) == pytest.approx(3 * RES)  # the map's edge
    assert wall_clearance(truth, np.array([[10.5, 20.0]]), RES, 0.5) == pytest.approx(0.5)  # capped


@settings(max_examples=100, deadline=None)
@given(st.floats(0.0, 1e-3), st.floats(0.0, 1e-3))
def test_singularity_is_guarded(dx, dy):
    known = np.zeros((200, 200), np.int8)
    known[100, 100] = 1
    f = force_on([(5.0, 5.0), (5.0 + dx, 5.0 + dy)], known=known, frontier=(100 * 200 + 101,))
    assert np.isfinite(f).all()
    assert np.linalg.norm(f) <= 2 * FieldParams().f_max + FieldParams().f_att_max + 1e-9


@pytest.mark.parametrize("kw, key", [({"rho0_obs": 2.0}, "condition (4)"), ({"k_att": -1.0}, "k_att"),
                                     ({"rho0_rob": 0.0}, "rho0_rob"), ({"nu": math.nan}, "nu"),
                                     ({"nu": math.inf}, "nu"), ({"guarded_move": 1}, "guarded_move")])
def test_bad_parameters_are_rejected(kw, key):
    with pytest.raises(ScenarioError, match=key.replace("(", r"\(").replace(")", r"\)")):
        FieldParams(**kw)
