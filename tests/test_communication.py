"""Communication: how the radio held the team together (link up-time, knowledge age) against a
brute-force count over every step and pair, and the reconnection baseline."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from troopers import Scenario
from troopers.metrics import contact_metrics
from troopers.scenario import build_simulation


def _brute_force(t: np.ndarray, teams: np.ndarray) -> tuple[float | None, float | None]:
    """Every step, every robot and every ordered pair, directly."""
    steps, n = teams.shape
    if n < 2:
        return None, None
    last = np.zeros((n, n))
    ages, up, alive = [], np.zeros(n), np.zeros(n)
    for s in range(steps):
        lab = teams[s]
        for i in range(n):
            if lab[i] < 0:
                continue
            alive[i] += 1
            up[i] += any(lab[j] == lab[i] for j in range(n) if j != i)
            for j in range(n):
                if j != i and lab[j] >= 0:
                    if lab[j] == lab[i]:
                        last[i, j] = t[s]
                        ages.append(0.0)
                    else:
                        ages.append(t[s] - last[i, j])
    seen = alive > 0
    return (float((up[seen] / alive[seen]).mean()) if seen.any() else None,
            float(np.mean(ages)) if ages else None)


@settings(max_examples=150, deadline=None)
@given(st.integers(1, 5), st.integers(1, 30), st.integers(0, 2**32 - 1))
def test_contact_metrics_are_the_brute_force_count(n, steps, seed):
    rng = np.random.default_rng(seed)
    teams = rng.integers(-1, 3, (steps, n))
    teams = np.where(rng.random((steps, n)) < 0.6, np.roll(teams, 1, axis=0), teams)  # runs of equal rows
    lost = rng.integers(0, steps + 1, n)  # a lost robot stays lost
    teams[np.arange(steps)[:, None] >= lost[None, :]] = -1
    t = np.arange(steps) * 0.1
    got, want = contact_metrics(t, teams), _brute_force(t, teams)
    for g, w in zip(got, want):
        assert (g is None) == (w is None)
        if g is not None:
            assert g == pytest.approx(w, abs=1e-9)


def test_a_team_held_together_has_full_uptime_and_no_age_and_a_short_radio_splits_it():
    whole = build_simulation(Scenario(t_max=20.0)).run(seed=0).summary
    assert (whole["link_uptime"], whole["knowledge_age_mean"]) == (1.0, 0.0)
    short = build_simulation(Scenario(t_max=20.0).with_overrides({"comm_range": 3.0, "r_lead": 3.0})).run(seed=0)
    teams = short.teams
    assert (teams.max(axis=1) > 0).any()  # the team did split
    uptime, age = contact_metrics(short.t, teams)
    assert (short.summary["link_uptime"], short.summary["knowledge_age_mean"]) == (round(uptime, 6), round(age, 6))
    assert 0.0 < uptime < 1.0 and age > 0.0


def test_a_robot_out_of_contact_returns_to_where_it_last_had_a_teammate():
    """The reconnection baseline (troopers.policies.reconnect): a robot alone for longer than
    ``reconnect_after`` is sent back along a path that ends at the cell of its last contact, and
    explores again once it is back in contact or has arrived alone."""
    sc = Scenario(map="../shared/maps/dungeon-easy-1.yaml", starts=((26.03, 20.38),), robots=4, sensor_range=2.5,
                  t_max=120.0).with_overrides({"strategy": "nearest", "comm_range": 3.0, "reconnect_after": 5.0})
    sim = build_simulation(sc)
    sim.reset(sc.seed)
    rule = sim.policy._back
    returns = ends = 0
    was = rule.returning.copy()
    while sim.termination is None:
        alone_since = rule.alone_since.copy()
        team, active, left = sim.team_of.copy(), sim.active.copy(), sim.path_remaining.copy()
        sim.step()  # (the rule decides at the step's start, on the state before it)
        started = rule.returning & ~was
        for i in np.flatnonzero(started):
            returns += 1
            assert sim.t - sim.config.dt - alone_since[i] >= 5.0 - 1e-9
            end = sim.planned_paths()[i][-1]
            assert np.allclose(end, sim.view.cell_centres(np.array([rule.contact[i]]))[0])
        for i in np.flatnonzero(was & ~rule.returning & sim.active):
            ends += 1
            assert ((team == team[i]) & active).sum() > 1 or left[i] == 0  # back in contact, or arrived
        was = rule.returning.copy()
    assert returns >= 3 and ends >= 1 and sim.termination == "complete"
    plain = build_simulation(sc.with_overrides({"reconnect_after": float("inf")})).run(seed=sc.seed)
    assert plain.summary["t_complete"] != sim.result().summary["t_complete"]  # the rule changed the run


def test_reconnect_after_is_checked_and_only_planned_baselines_take_it():
    from troopers.errors import ScenarioError

    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ScenarioError, match="reconnect_after"):
            Scenario().with_overrides({"strategy": "nearest", "reconnect_after": bad})
    with pytest.raises(ScenarioError, match="reconnect_after"):
        Scenario().with_overrides({"strategy": "leader", "reconnect_after": 5.0})
