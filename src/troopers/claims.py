"""The claims of Renzaglia & Martinelli (SSRR 2010, section IV), judged from paired runs.

Each figure's claim is split into parts that can be measured on runs of the same seeds (the same
deployments) with several strategies. A part *holds*, *fails* or is *undecided*:

- "every run completes" holds only when all runs end ``complete`` (the paper: the leader "assures
  the accomplishment of the task for every kind of environment");
- "completes" / "does not complete" are judged by the Wilson 95 % interval of the rate: it holds
  when the whole interval lies on the claimed side of one half, fails when it lies on the other
  side, and is undecided otherwise;
- "A is faster / explores more than B" is judged by the 95 % interval of the mean per-seed
  difference (:func:`~troopers.stats.paired_difference`) in the same way, against 0.

A claim *agrees* when every part holds, *disagrees* when none does, and is reproduced *partly*
otherwise. ``t_99`` of a run that never reached 99 % counts as its time limit, a lower bound on
its real value, so a measured speed-up of the leader over such runs is an underestimate.

References
----------
A. Renzaglia and A. Martinelli, "Potential field based approach for coordinate exploration with a
multi-robot team", IEEE SSRR 2010, section IV and figures 2-7.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping, Sequence

import numpy as np

from .stats import Paired, paired_difference, wilson_interval

__all__ = ["Part", "Claim", "scene_claims", "baseline_rows", "t99_or_limit", "explored_at_time"]

#: ``(summary, t, explored)`` of each seed, in seed order, per strategy.
Runs = Mapping[str, Sequence[tuple[dict, np.ndarray, np.ndarray]]]


@dataclass(frozen=True)
class Part:
    """One measurable part of a claim: what it says, what was measured, and whether it holds
    (True), fails (False) or is undecided (None)."""

    says: str
    measured: str
    holds: bool | None
    strategies: tuple[str, ...] = ()


@dataclass(frozen=True)
class Claim:
    """A figure's claim, its parts and, when a shortened time limit may explain a part that did
    not hold, a note saying so."""

    figure: int
    paper: str
    parts: tuple[Part, ...]
    note: str = ""

    @property
    def verdict(self) -> str:
        """``agrees`` (every part holds), ``disagrees`` (none holds) or ``partly``."""
        held = [p.holds is True for p in self.parts]
        return "agrees" if all(held) else ("disagrees" if not any(held) else "partly")


# ------------------------------------------------------------------------ per-run measures
def t99_or_limit(summary: dict) -> float:
    """``t_99`` [s], or the run's time limit when it never reached 99 %."""
    return summary["t_99"] if summary["t_99"] is not None else summary["t_max"]


def explored_at_time(t: np.ndarray, explored: np.ndarray, when: float) -> float:
    """The explored fraction at time ``when`` (a finished run keeps its last value)."""
    return float(np.interp(when, t, explored, right=explored[-1]))


# ---------------------------------------------------------------------------- part builders
def _seeds(runs: Runs, *strategies: str) -> None:
    seeds = [[s["seed"] for s, _, _ in runs[x]] for x in strategies]
    if any(sd != seeds[0] for sd in seeds):
        raise ValueError(f"strategies {strategies} were not run on the same seeds")


def _every_run_completes(runs: Runs, strategy: str) -> Part:
    k = sum(s["termination"] == "complete" for s, _, _ in runs[strategy])
    n = len(runs[strategy])
    return Part(f"`{strategy}` completes every run", f"{k}/{n} runs complete", k == n, (strategy,))


def _judged(side: int, claimed: int) -> bool | None:
    """Holds when the interval lies on the claimed side, fails on the other, else undecided."""
    return True if side == claimed else (False if side == -claimed else None)


def _rate_part(says: str, events: Sequence[bool], counted: str, claimed_most: bool, strategy: str) -> Part:
    """A part claiming that the events happen in most runs (or in few), by the Wilson interval."""
    k, n = int(sum(events)), len(events)
    low, high = wilson_interval(k, n)
    side = 1 if low >= 0.5 else (-1 if high < 0.5 else 0)
    return Part(says, f"`{strategy}` {counted} in {k}/{n} runs [95 % CI {100 * low:.0f}-{100 * high:.0f} %]",
                _judged(side, 1 if claimed_most else -1), (strategy,))


def _rate(runs: Runs, strategy: str, says: str, event: Callable[[dict], bool], counted: str,
          claimed_most: bool) -> Part:
    return _rate_part(says, [event(s) for s, _, _ in runs[strategy]], counted, claimed_most, strategy)


def _paired_part(says: str, d: Paired, sign: int, a: str, b: str, unit: str, scale: float = 1.0) -> Part:
    return Part(says, f"`{a}` - `{b}`: {d.text(unit, scale)}", _judged(d.side(), sign), (a, b))


def _paired(runs: Runs, a: str, b: str, says: str, measure: Callable[[dict, np.ndarray, np.ndarray], float],
            sign: int, unit: str) -> Part:
    """A part claiming that ``measure(a) - measure(b)`` has the sign ``sign``, paired per seed."""
    _seeds(runs, a, b)
    d = paired_difference([measure(*r) for r in runs[a]], [measure(*r) for r in runs[b]])
    return _paired_part(says, d, sign, a, b, unit)


def _t99(s: dict, _t: np.ndarray, _e: np.ndarray) -> float:
    return t99_or_limit(s)


def _stalling(s: dict, _t: np.ndarray, _e: np.ndarray) -> float:
    return s["stall_time_total"]


def _field_at_leader_end(runs: Runs) -> list[tuple[float, float]]:
    """Per seed: (leader's, field's) explored fraction when the leader's run ended."""
    _seeds(runs, "leader", "field")
    out = []
    for (sl, _, el), (_, tf, ef) in zip(runs["leader"], runs["field"]):
        out.append((float(el[-1]), explored_at_time(tf, ef, sl["sim_time"])))
    return out


# ----------------------------------------------------------------------------- the claims
def scene_claims(scene: str, runs: Runs, shortened_to: float | None = None) -> list[Claim]:
    """The claims of the figures that ``scene`` reproduces, judged on ``runs`` (which must hold
    ``leader`` and ``field``). ``shortened_to``: the time limit [s], when it was shortened."""
    def field_completes(claimed_most: bool, says: str) -> Part:
        return _rate(runs, "field", says, lambda s: s["termination"] == "complete", "completes", claimed_most)

    leader_done = _every_run_completes(runs, "leader")
    faster = _paired(runs, "field", "leader", "`leader` reaches 99 % sooner (paired per seed)", _t99, 1, " s")
    claims: list[tuple[int, str, tuple[Part, ...]]] = []
    if scene == "paper-fig2":
        claims.append((2, "With the proposed method three robots (r = 2 m) spread out and explore a complex "
                          "non-convex environment.", (leader_done,)))
    if scene == "paper-fig3":
        pairs = _field_at_leader_end(runs)
        less = _paired_part("when `leader`'s run ends, `field` has explored less (paired per seed)",
                            paired_difference([a for a, _ in pairs], [b for _, b in pairs]), 1,
                            "leader", "field", " % explored", 100)
        not_done = _rate_part("at that time `field` has not accomplished the exploration (it is below 99 %)",
                              [b < 0.99 for _, b in pairs], "is below 99 % then", True, "field")
        claims.append((3, "Three robots with r = 2.5 m: (a) with the leader the team explores the whole "
                          "environment; (b) after the same time, without leaders, the exploration is not "
                          "accomplished.", (leader_done, less, not_done)))
    if scene == "paper-fig4":
        also = field_completes(True, "`field` completes too")
        claims.append((4, "Four robots with r = 1.5 m and another deployment: even without leaders the "
                          "exploration is achieved, but in a longer time.", (leader_done, also, faster)))
        calmer = _paired(runs, "field", "leader", "`leader` stalls less (summed stall time, paired per seed)",
                         _stalling, 1, " s")
        claims.append((5, "The explored fraction over time: both methods complete the task, the proposed "
                          "one faster, with less stalling.", (leader_done, also, faster, calmer)))
    if scene == "paper-fig6":
        fails = field_completes(False, "`field` does not complete")
        claims.append((6, "Three robots with r = 2 m among other obstacles: without leaders the team reaches a "
                          "local minimum and cannot finish the exploration; with the leader it does.",
                          (leader_done, fails)))
        short = _rate(runs, "field", "`field` stops short of the whole map (below 99 % at the end)",
                      lambda s: s["explored_fraction"] < 0.99, "ends below 99 %", True)
        stuck = _rate(runs, "field", "`field` stops in a local minimum it cannot get over (every robot "
                      "stalled and nothing new seen for `stall_time`)", lambda s: s["termination"] == "stalled",
                      "ends stalled", True)
        claims.append((7, "Without leaders the team reaches a local minimum and cannot get over it, short of "
                          "the whole map; the leader's explored fraction rises to the end with no stalling "
                          "configuration.", (leader_done, short, stuck)))
    return [Claim(fig, paper, parts, _limit_note(runs, parts, shortened_to)) for fig, paper, parts in claims]


def _limit_note(runs: Runs, parts: tuple[Part, ...], shortened_to: float | None) -> str:
    if shortened_to is None:
        return ""
    involved = sorted({x for p in parts if p.holds is not True for x in p.strategies})
    hit = {x: sum(s["termination"] == "timeout" for s, _, _ in runs[x]) for x in involved}
    named = [f"{k} of the {len(runs[x])} runs of `{x}`" for x, k in hit.items() if k]  # only those that hit it
    if not named:
        return ""
    return (f"{' and '.join(named)} hit the shortened time limit of {shortened_to:g} s: the parts that did not "
            "hold may be due to it.")


def baseline_rows(runs: Runs, reference: str = "leader") -> list[dict]:
    """Every other strategy against ``reference``, paired per seed: completion counts and the
    difference of ``t_99`` (the time limit where 99 % was not reached), ``other - reference``."""
    rows = []
    for other in runs:
        if other == reference:
            continue
        _seeds(runs, reference, other)
        d = paired_difference([t99_or_limit(s) for s, _, _ in runs[other]], [t99_or_limit(s) for s, _, _ in runs[reference]])
        rows.append({"strategy": other, "complete": sum(s["termination"] == "complete" for s, _, _ in runs[other]),
                     "runs": len(runs[other]), "t99_diff": d,
                     "beats_reference": d.side() == -1, "loses_to_reference": d.side() == 1})
    return rows
