"""The verdicts of the paper's claims on hand-made runs with known answers: a part holds, fails or
is undecided from its interval, and a claim agrees, partly agrees or disagrees from its parts."""

from __future__ import annotations

import numpy as np
import pytest

from troopers.claims import Claim, Part, baseline_rows, scene_claims, t99_or_limit


def run(strategy, seed, termination="complete", t_99=30.0, explored=1.0, end=None, stall=0.0):
    end = end if end is not None else (t_99 if t_99 is not None else 300.0)
    summary = {"strategy": strategy, "seed": seed, "termination": termination, "t_99": t_99, "t_max": 300.0,
               "explored_fraction": explored, "sim_time": end, "stall_time_total": stall}
    t = np.array([0.0, end])
    return summary, t, np.array([0.0, explored])


def runs(**per_strategy):
    return {s: [run(s, k, **kw) for k, kw in enumerate(v)] for s, v in per_strategy.items()}


LEADER = [{"t_99": 30.0 + k % 3} for k in range(20)]
STUCK = [{"termination": "stalled", "t_99": None, "explored": 0.5, "end": 80.0, "stall": 40.0} for _ in range(20)]
SLOW = [{"t_99": 60.0 + k % 5, "stall": 10.0} for k in range(20)]


def verdicts(scene, r, shortened_to=None):
    return {c.figure: c.verdict for c in scene_claims(scene, r, shortened_to)}


def test_a_claim_agrees_only_when_every_part_holds():
    assert Claim(1, "", (Part("a", "", True), Part("b", "", True))).verdict == "agrees"
    assert Claim(1, "", (Part("a", "", True), Part("b", "", None))).verdict == "partly"
    assert Claim(1, "", (Part("a", "", False), Part("b", "", None))).verdict == "disagrees"


def test_fig6_and_7_agree_when_the_field_is_stuck_and_the_leader_always_finishes():
    assert verdicts("paper-fig6", runs(leader=LEADER, field=STUCK)) == {6: "agrees", 7: "agrees"}
    # one leader run that does not finish breaks "the leader always completes"
    lost = runs(leader=LEADER[:19] + [{"termination": "timeout", "t_99": None, "explored": 0.9}], field=STUCK)
    assert verdicts("paper-fig6", lost) == {6: "partly", 7: "partly"}
    # a field that finishes everything contradicts the claim except for the leader's part
    assert verdicts("paper-fig6", runs(leader=LEADER, field=SLOW)) == {6: "partly", 7: "partly"}
    parts = scene_claims("paper-fig6", runs(leader=LEADER, field=SLOW))[0].parts
    assert [p.holds for p in parts] == [True, False]


def test_fig4_needs_both_to_finish_and_the_leader_sooner():
    assert verdicts("paper-fig4", runs(leader=LEADER, field=SLOW)) == {4: "agrees", 5: "agrees"}
    # the field completes 4 of 20: the claim is reproduced only in part
    few = SLOW[:4] + STUCK[4:]
    claim = scene_claims("paper-fig4", runs(leader=LEADER, field=few))[0]
    assert claim.verdict == "partly" and [p.holds for p in claim.parts] == [True, False, True]
    assert "completes in 4/20 runs [95 % CI 8-42 %]" in claim.parts[1].measured
    # 10 of 20: the rate's interval contains one half, undecided
    half = scene_claims("paper-fig4", runs(leader=LEADER, field=SLOW[:10] + STUCK[10:]))[0]
    assert half.parts[1].holds is None


def test_a_difference_within_noise_is_undecided():
    noisy = [{"t_99": 30.0 + (5 if k % 2 else -5)} for k in range(20)]  # the same mean as the leader's
    faster = scene_claims("paper-fig4", runs(leader=LEADER, field=noisy))[0].parts[2]
    assert faster.holds is None and "CI" in faster.measured


def test_fig3_compares_the_field_at_the_leaders_end():
    field = [{"termination": "complete", "t_99": 200.0, "explored": 1.0, "end": 200.0} for _ in range(20)]
    r = runs(leader=LEADER, field=field)  # explored grows linearly to 1 at 200 s: ~15 % at the leader's end
    parts = scene_claims("paper-fig3", r)[0].parts
    assert [p.holds for p in parts] == [True, True, True]
    assert "+84" in parts[1].measured  # 1 - 31/200 on average, in per cent


def test_the_note_names_the_shortened_limit_only_when_timeouts_may_explain_a_part():
    timed_out = [{"termination": "timeout", "t_99": None, "explored": 0.8, "end": 40.0} for _ in range(20)]
    claim = scene_claims("paper-fig4", runs(leader=LEADER, field=timed_out), shortened_to=40.0)[0]
    assert claim.verdict == "partly" and "20 of the 20 runs of `field` hit the shortened time limit of 40 s" in claim.note
    assert "`leader`" not in claim.note  # the leader's runs completed: the note does not name them
    assert scene_claims("paper-fig4", runs(leader=LEADER, field=SLOW), shortened_to=100.0)[0].note == ""


def test_baselines_are_paired_against_the_leader():
    quick = [{"t_99": 20.0 + k % 3} for k in range(20)]
    rows = {r["strategy"]: r for r in baseline_rows(runs(leader=LEADER, nearest=quick, field=STUCK))}
    assert rows["nearest"]["beats_reference"] and rows["nearest"]["t99_diff"].mean == pytest.approx(-10.0)
    assert rows["field"]["loses_to_reference"] and rows["field"]["complete"] == 0
    assert t99_or_limit(run("field", 0, **STUCK[0])[0]) == 300.0  # never at 99 %: the time limit
    with pytest.raises(ValueError, match="same seeds"):
        baseline_rows({"leader": [run("leader", 0)], "nearest": [run("nearest", 1)]})


def test_effect_sizes_are_given_from_five_pairs_on():
    from troopers.stats import paired_difference

    two = paired_difference([10.0, 12.0], [14.0, 15.1]).text(" s")
    five = paired_difference([10.0, 12.0, 11.0, 13.0, 12.5], [14.0, 15.0, 16.0, 15.5, 17.0]).text(" s")
    assert "d_z" not in two and "n = 2" in two
    assert "d_z = " in five and "n = 5" in five
