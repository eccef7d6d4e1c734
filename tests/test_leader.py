"""The paper's strategy: the hierarchy of leaders, communication, faults, determinism."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from troopers import Scenario, run_scenario
from troopers.errors import ScenarioError
from troopers.policies import make_policy
from troopers.policies.leader import assign_roles
from troopers.scenario import build_simulation


def roles(xy, r_lead=6.0, previous=None, local=True, active=None, team=None):
    xy = np.asarray(xy, float)
    active = np.ones(len(xy), bool) if active is None else np.asarray(active)
    previous = np.zeros(len(xy), np.int64) if previous is None else np.asarray(previous)
    team = np.zeros(len(xy), np.int64) if team is None else np.asarray(team)
    return assign_roles(xy, active, team, previous, r_lead, local).tolist()


def test_a_robot_alone_leads_and_a_robot_near_a_leader_follows():
    assert roles([(0, 0), (1, 0), (2, 0)]) == [1, 0, 0]  # robot 0 leads, the rest are near it
    assert roles([(0, 0), (1, 0), (10, 0)]) == [1, 0, 1]  # a robot with no leader within r_lead leads
    assert roles([(0, 0), (10, 0), (11, 0)]) == [1, 1, 0]  # ... and its neighbour follows it
    assert roles([(0, 0), (1, 0), (10, 0)], local=False) == [1, 0, 0]  # single leader


def test_a_trooper_beside_a_lower_ranked_leader_stays_a_trooper():
    # robot 1 outranks leader 2 but is a trooper: only leaders compare ranks
    assert roles([(0, 0), (10, 0), (11, 0)], previous=[1, 0, 1]) == [1, 0, 1]
    # ... however many lower-ranked leaders it meets
    assert roles([(0, 0), (10, 0), (11, 0), (9, 0)], previous=[1, 0, 1, 0]) == [1, 0, 1, 0]


def test_two_leaders_meeting_the_lower_ranked_steps_down():
    assert roles([(0, 0), (10, 0), (12, 0)], previous=[1, 1, 1]) == [1, 1, 0]
    assert roles([(0, 0), (3, 0)], previous=[1, 1]) == [1, 0]
    # a chain 1 - 2 - 3 of leaders 5 m apart: 2 gives way to 1; 3, no longer near a leader, stays one
    assert roles([(-20, 0), (0, 0), (5, 0), (10, 0)], previous=[1, 1, 1, 1]) == [1, 1, 0, 1]
    # leaders farther apart than r_lead keep their roles
    assert roles([(0, 0), (7, 0), (14, 0)], previous=[1, 1, 1]) == [1, 1, 1]


def test_a_trooper_whose_leader_gives_up_waits_a_step():
    # leader 2 gives way to leader 1; trooper 3 detected leader 2 as the step began: it stays a
    # trooper now, and leads in the next step, when it detects no leader
    xy = [(-20, 0), (0, 0), (5, 0), (10, 0)]
    first = roles(xy, previous=[1, 1, 1, 0])
    assert first == [1, 1, 0, 0]
    assert roles(xy, previous=first) == [1, 1, 0, 1]


def test_two_troopers_alone_together_the_higher_ranked_leads():
    assert roles([(0, 0), (10, 0), (11, 0)], previous=[1, 0, 0]) == [1, 1, 0]
    assert roles([(0, 0), (11, 0), (10, 0)], previous=[1, 0, 0]) == [1, 1, 0]


def test_a_lost_leader_is_replaced():
    # the permanent leader lost: the next in rank takes over
    assert roles([(0, 0), (1, 0), (2, 0)], previous=[1, 0, 0], active=[False, True, True]) == [0, 1, 0]
    # a local leader lost: its trooper, with no other leader within r_lead, becomes one
    assert roles([(0, 0), (10, 0), (11, 0)], previous=[1, 1, 0], active=[True, False, True]) == [1, 0, 1]
    # the permanent leader lost beside a local leader: the local leader is the next in rank anyway
    assert roles([(0, 0), (1, 0), (20, 0)], previous=[1, 0, 1], active=[False, True, True]) == [0, 1, 1]


def test_sub_teams_split_and_merged_by_the_radio():
    # a leader of another sub-team (out of communication) is not detected
    assert roles([(0, 0), (1, 0), (2, 0)], team=[0, 1, 1]) == [1, 1, 0]
    assert roles([(0, 0), (1, 0), (2, 0)], previous=[1, 0, 0], team=[0, 1, 1]) == [1, 1, 0]
    # split: two leaders 3 m apart in different sub-teams both keep leading
    assert roles([(0, 0), (3, 0)], previous=[1, 1], team=[0, 1]) == [1, 1]
    # ... merged into one sub-team: the lower-ranked steps down
    assert roles([(0, 0), (3, 0)], previous=[1, 1], team=[0, 0]) == [1, 0]


@settings(max_examples=200, deadline=None)
@given(st.integers(2, 8).flatmap(lambda n: st.tuples(
    st.lists(st.tuples(st.floats(0, 30), st.floats(0, 30)), min_size=n, max_size=n),
    st.lists(st.integers(0, 1), min_size=n, max_size=n),
    st.lists(st.booleans(), min_size=n, max_size=n),
    st.lists(st.integers(0, 1), min_size=n, max_size=n))))
def test_the_rule_leaves_every_robot_led_and_no_two_leaders_close(case):
    xy, previous, active, team = (np.asarray(v) for v in case)
    xy = xy.astype(float)
    out = np.asarray(roles(xy, previous=previous, active=active, team=team))
    near = (np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1)) <= 6.0) & (team[:, None] == team[None])
    np.fill_diagonal(near, False)
    lead = (out == 1) & active
    assert not out[~active].any()
    if active.any():
        assert out[np.flatnonzero(active)[0]] == 1  # the highest-ranked active robot leads
    was = (previous == 1) & active  # leaders as the step began
    for i in np.flatnonzero(active)[1:]:  # after the permanent leader
        assert lead[i] or (near[i] & (lead | was)).any()  # every robot is a leader or detects one
        if lead[i]:
            assert not (near[i] & lead).any()  # no two leaders of a sub-team within r_lead
        if previous[i] == 0 and (near[i] & (lead | was)).any():
            assert out[i] == 0  # a trooper that detects a leader stays a trooper
        if previous[i] == 1 and not (near[i, :i] & lead[:i]).any():
            assert out[i] == 1  # a leader keeps its role until a higher-ranked leader is near


def test_paper_constraints_are_enforced():
    with pytest.raises(ScenarioError, match=r"condition \(8\)"):
        make_policy("leader", r_lead=1.0)  # r_lead must exceed rho0_rob
    with pytest.raises(ScenarioError, match=r"condition \(9\)"):
        build_simulation(Scenario(strategy="leader", comm_range=3.0)).reset(0)  # r_lead 6 > R_com 3
    with pytest.raises(ScenarioError, match="k_att"):
        make_policy("nearest", k_att=1.0)


def test_single_leader_switch_keeps_one_leader():
    r = run_scenario(Scenario(map="office", robots=4, strategy="leader", seed=1,
                              params=(("single_leader", True),)))
    assert r.leaders_max == 1 and r.role_changes == 0 and r.termination == "complete"


def test_short_communication_splits_the_team_into_led_sub_teams():
    sc = Scenario(map="office", robots=4, strategy="leader", seed=2, comm_range=2.5,
                  params=(("r_lead", 2.5), ("rho0_rob", 1.0), ("rho0_obs", 0.3)))
    sim = build_simulation(sc)
    decide = sim.policy.act
    most_teams = [1]

    promoted = [0]

    def checked_act(view):
        before = sim.policy.roles.copy()
        action = decide(view)
        most_teams[0] = max(most_teams[0], view.n_teams)
        for team in range(view.n_teams):  # at every decision, every sub-team has a leader
            assert action.roles[(view.team == team) & view.active].max() == 1
        xy = view.xy
        for i in np.flatnonzero((before == 0) & (action.roles == 1) & view.active):
            promoted[0] += 1  # a trooper takes the lead only with no leader of its sub-team within r_lead
            others = (action.roles == 1) & (view.team == view.team[i]) & (np.arange(len(xy)) != i)
            assert (np.hypot(*(xy[others] - xy[i]).T) > 2.5).all()
        return action

    sim.policy.act = checked_act
    r = sim.run(seed=sc.seed)
    most_teams = most_teams[0]
    assert most_teams > 1 and r.leaders_max > 1 and promoted[0] > 0
    assert r.termination == "complete" and r.explored_fraction >= 0.99 and r.wall_contacts == 0
    kinds = [(e["robot"], e["role"]) for e in r.events if e["kind"] == "role"]
    assert any(role == "trooper" for _, role in kinds)  # local leaders give way when teams regroup


def test_losing_robot_0_mid_run_still_completes():
    sc = Scenario(map="paper-fig3", robots=3, strategy="leader", seed=4, losses=((0, 5.0),))
    r = run_scenario(sc)
    assert r.termination == "complete" and r.explored_fraction >= 0.99
    lost = [e for e in r.events if e["kind"] == "lost"]
    assert lost == [{"t": pytest.approx(5.0), "kind": "lost", "robot": 0}]
    changes = [e for e in r.events if e["kind"] == "role"]
    assert r.role_changes == len(changes) and all(e["robot"] != 0 for e in changes)  # a loss is no role change
    after = r.roles[r.t > 5.0 + 1e-9]
    assert (after[:, 0] == 0).all() and (after[:, 1:].max(axis=1) == 1).all()  # always a leader left
    assert r.trajectories[-1, 0].tolist() == pytest.approx(r.trajectories[51, 0].tolist())  # it stopped


def test_losing_every_robot_fails():
    r = run_scenario(Scenario(map="open", robots=2, strategy="leader", losses=((0, 1.0), (1, 2.0))))
    assert r.termination == "failed"


def test_field_stalls_in_a_trap_where_the_leader_completes():
    base = Scenario(map="paper-fig6", robots=3, strategy="field", sensor_range=2.0, seed=0, t_max=300.0)
    field = run_scenario(base)
    leader = run_scenario(base.replace(strategy="leader"))
    assert field.termination in ("stalled", "timeout") and field.explored_fraction < 0.99
    assert field.stalls > 0 and field.wall_contacts == 0
    assert leader.termination == "complete" and leader.explored_fraction >= 0.99


def test_detection_by_range_ignores_cut_links():
    base = Scenario(map="office", robots=4, strategy="leader", seed=2, walls_block_links=True, t_max=60.0)
    by_team = run_scenario(base)
    by_range = run_scenario(base.replace(params=(("detection", "range"),)))
    assert by_team.leaders_max > by_range.leaders_max  # leaders behind walls still count by range
    with pytest.raises(ScenarioError, match="detection"):
        make_policy("leader", detection="radio")


def test_always_closest_replans_every_step_and_still_completes():
    sc = Scenario(map="paper-fig3", robots=3, strategy="leader", seed=1, params=(("always_closest", True),))
    sim = build_simulation(sc)
    plans = []
    chase = sim.policy.act

    def counting(s):
        action = chase(s)
        plans.append(0 in action.paths)
        return action

    sim.policy.act = counting
    r = sim.run(seed=sc.seed)
    assert r.termination == "complete" and np.mean(plans) > 0.95


def test_walls_can_block_the_radio():
    base = Scenario(map="office", robots=4, strategy="leader", seed=2, walls_block_links=True)
    sim = build_simulation(base)
    sim.reset(base.seed)
    teams = 1
    while not sim.step():
        teams = max(teams, len(sim.beliefs))
    r = sim.result()
    assert teams > 1 and r.leaders_max > 1
    assert r.termination == "complete" and r.explored_fraction >= 0.99


def test_link_loss_is_seeded_and_changes_the_run():
    base = Scenario(map="office", robots=4, strategy="leader", seed=2, comm_range=6.0, link_loss=0.5)
    a, b = run_scenario(base), run_scenario(base)
    assert a.events == b.events and a.sim_time == b.sim_time
    assert a.termination == "complete"
    with pytest.raises(ScenarioError, match="link_loss"):
        Scenario(link_loss=1.5)
