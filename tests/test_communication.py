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


@pytest.mark.parametrize("maps", [{}, {"link_rate": 1e4}], ids=["merged", "sent"])
def test_a_robot_out_of_contact_returns_to_where_it_last_had_a_teammate(maps):
    """The reconnection baseline (troopers.policies.reconnect): a robot alone for longer than
    ``reconnect_after`` is sent back along a path that ends at the cell of its last contact, and
    explores again once it is back in contact or has arrived alone; with maps merged at once and
    with maps sent by messages (the radio's sub-teams decide who is alone)."""
    sc = Scenario(map="../shared/maps/dungeon-easy-1.yaml", starts=((26.03, 20.38),), robots=4, sensor_range=2.5,
                  t_max=120.0).with_overrides({"strategy": "nearest", "comm_range": 3.0, "reconnect_after": 5.0,
                                               **maps})
    sim = build_simulation(sc)
    sim.reset(sc.seed)
    rule = sim.policy._back
    returns = ends = 0
    was = rule.returning.copy()
    while sim.termination is None:
        alone_since = rule.alone_since.copy()
        team, active, left = sim.labels.copy(), sim.active.copy(), sim.path_remaining.copy()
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


# ------------------------------------------------------------------ maps sent by messages
from troopers.exchange import HEADER_BYTES, POSE_BYTES, RUN_BYTES, MapExchange, message_bytes  # noqa: E402


def _encoded_by_hand(cells) -> int:
    """Runs of consecutive indices walked one by one."""
    if len(cells) == 0:
        return 0
    s = sorted(cells)
    runs = 1 + sum(b != a + 1 for a, b in zip(s, s[1:]))
    return HEADER_BYTES + RUN_BYTES * runs + (2 * len(s) + 7) // 8


@settings(max_examples=200, deadline=None)
@given(st.sets(st.integers(0, 400), max_size=120))
def test_message_bytes_is_the_run_length_encoding(cells):
    assert message_bytes(np.array(sorted(cells), dtype=np.int64)[::-1]) == _encoded_by_hand(cells)


def _maps(n: int, size: int) -> list[np.ndarray]:
    return [np.full(size, -1, dtype=np.int8) for _ in range(n)]


def _discover(ex: MapExchange, maps, robot: int, cells, t: float = 0.0) -> None:
    cells = np.asarray(cells, dtype=np.int64)
    maps[robot][cells] = ex._truth[cells]
    ex.learned(robot, cells, t)


def test_a_link_carries_what_its_rate_pays_for_and_the_longest_such_prefix():
    rate, dt = 2000.0, 0.1
    truth = (np.arange(5000) % 3 == 0).astype(np.int8)
    ex, maps = MapExchange(2, rate, 0.0, dt, truth), _maps(2, 5000)
    order = np.random.default_rng(0).permutation(5000)[:3000]
    _discover(ex, maps, 0, order)
    for s in range(30):
        before = int(ex.have[1, 0])
        told = 4 * 2 if s == 0 else 0  # the holdings, once
        credit = ex.credit[0, 1] + rate * dt - POSE_BYTES - told  # what this step may spend on the map
        ex.step(s * dt, maps, np.array([[0, 1]]), np.zeros(2, np.int64), lambda i, c: None)
        after = int(ex.have[1, 0])
        assert message_bytes(order[before:after]) <= credit and ex.credit[0, 1] >= 0  # never more than it carried
        if after < len(order):  # and the longest prefix it paid for
            assert message_bytes(order[before: after + 1]) > credit
        assert np.array_equal(np.flatnonzero(maps[1] >= 0), np.sort(order[:after]))
    assert np.array_equal(maps[1][maps[1] >= 0], truth[maps[1] >= 0])  # what arrived is the truth


def test_latency_delays_arrival_and_maps_travel_hop_by_hop():
    truth = np.zeros(100, dtype=np.int8)
    ex, maps = MapExchange(3, float("inf"), 0.5, 0.1, truth), _maps(3, 100)
    _discover(ex, maps, 0, range(10))
    chain = np.array([[0, 1], [1, 2]])
    arrived = {}
    for s in range(20):
        t = round(s * 0.1, 10)
        ex.step(t, maps, chain, np.zeros(3, np.int64), lambda i, c: arrived.setdefault(i, t))
    assert arrived == {1: 0.5, 2: 1.0}  # sent at 0, arrives at 0.5 and is sent on at once: 1.0
    assert (maps[2][:10] == 0).all() and ex.have[2, 0] == 10
    assert ex.cells_sent.tolist() == [10, 10, 0]  # robot 1 sent nothing back to robot 0, only on to 2


def test_a_robot_leaves_its_own_discoveries_to_itself_where_it_is_linked():
    truth = np.zeros(100, dtype=np.int8)
    ex, maps = MapExchange(3, float("inf"), 0.0, 0.1, truth), _maps(3, 100)
    _discover(ex, maps, 0, range(10))
    mesh = np.array([[0, 1], [0, 2], [1, 2]])
    for s in range(5):
        ex.step(s * 0.1, maps, mesh, np.zeros(3, np.int64), lambda i, c: None)
    assert ex.cells_sent.tolist() == [20, 0, 0] and (ex.have[:, 0] == 10).all()  # no cell sent twice


def test_the_time_to_merge_is_from_meeting_to_holding_what_either_held():
    truth = np.zeros(4000, dtype=np.int8)
    ex, maps = MapExchange(2, 4000.0, 0.0, 0.1, truth), _maps(2, 4000)
    _discover(ex, maps, 0, range(0, 4000, 2))  # 2000 cells apart from each other: 2000 runs
    _discover(ex, maps, 1, range(1, 600, 2))
    apart, met = np.array([0, 1]), np.zeros(2, np.int64)
    ex.step(0.0, maps, np.empty((0, 2), np.int64), apart, lambda i, c: None)
    held = None
    for s in range(1, 1000):  # they meet at t = 0.1
        ex.step(s * 0.1, maps, np.array([[0, 1]]), met, lambda i, c: None)
        if held is None and (ex.have == ex.log_length[None, :]).all():
            held = s * 0.1
            break
    assert [m[1:3] for m in ex.merges] == [(0, 1)] and ex.merges[0][3] == pytest.approx(held - 0.1)
    least = (2000 + 300) * (RUN_BYTES + 0.25) / 2  # bytes a link carries at the least: half the runs each way
    assert held - 0.1 >= least / 4000 - 0.1  # at 4 kB/s


@pytest.mark.parametrize("changes", [
    {"comm_range": 3.0, "r_lead": 3.0, "link_rate": 2000.0, "link_latency": 0.3},
    {"map": "gen:city:2:nx=40:ny=40:nz=12", "robots": 3, "comm_range": 8.0, "link_rate": 5000.0, "t_max": 20.0},
], ids=["plane", "city"])
def test_every_map_is_what_its_robot_sensed_and_what_arrived(changes):
    """The brute-force reference of a whole run with maps sent by messages: each robot's map is
    the union of its teammates' discoveries up to what it holds of each, every state the ground
    truth's, and the unlimited default keeps one merged map."""
    sc = Scenario(t_max=40.0).with_overrides(changes)
    sim = build_simulation(sc)
    sim.run(seed=sc.seed)
    ex = sim.exchange
    truth = sim.truth.reshape(-1)
    for i, belief in enumerate(sim.beliefs):
        flat = belief.known.reshape(-1)
        held = np.concatenate([ex.discoveries(k)[: ex.have[i, k]] for k in range(sim.n_robots)])
        assert np.array_equal(np.unique(held), np.flatnonzero(flat >= 0))
        assert np.array_equal(flat[held], truth[held])
        assert len(np.unique(ex.discoveries(i))) == ex.log_length[i] == ex.have[i, i]  # each cell once
    assert ex.cells_received.sum() > 0 and (ex.have < ex.log_length[None, :]).any()  # still on the way
    s = sim.result().summary
    assert s["bytes_sent_total"] == int(ex.bytes_sent.sum()) > 0 and len(s["bytes_sent"]) == sim.n_robots
    plain = build_simulation(Scenario(t_max=5.0)).run(seed=0).summary
    assert plain["bytes_sent"] is None and plain["bytes_sent_total"] is None
