"""Environment steps per second of ``troopers.env.parallel_env``, beside PettingZoo MPE's simple_spread.

Run::

    python benchmarks/bench_env.py             # about half a minute
    python benchmarks/bench_env.py --steps 2000 --repeats 1

What is measured
----------------
One env step is one ``env.step(actions)`` of a PettingZoo parallel env with every live agent
acting (for troopers: the simulator's whole step, the 4 agents' 64 x 64 crops, the rewards and the
infos). Actions are drawn beforehand with numpy (uniform in each agent's action box: velocities
in ``[-v_max, v_max]^2`` for troopers), so the timing is the environment's alone. When an episode ends the
env is reset and the reset is timed too. Numba compilation and the first episode's start are
excluded by a warm-up. Each configuration is timed ``--repeats`` times and the best is reported
(wall clock on a shared machine).

Configurations:

``troopers open``
    ``parallel_env(map="open", robots=4, crop=64)``: the built-in 10 m x 10 m open hall,
    200 x 200 cells of 0.05 m, velocity actions, shared reward.
``troopers rooms``
    the same on ``gen:rooms:1`` at 10 m x 10 m (200 x 200 cells, rooms and doors).
``troopers rooms individual``
    the same with ``reward="individual"`` (the per-robot credit of new cells).
``troopers rooms frontier``
    ``action="frontier"``: random choices among the k = 4 closest frontier targets, so nearly
    every step changes targets and pays a new search of the planner service (the worst case).
``troopers rooms frontier 0``
    the same, every agent always choosing its closest target (a search only when that changes).
``troopers city`` / ``troopers city frontier 0``
    MAVs over ``gen:city:3:nx=96:ny=96:nz=32`` (48 m x 48 m x 16 m of 0.5 m voxels) with
    16 x 16 x 16 crops and 10 m omni sensors: velocity actions, and every agent always choosing
    its closest frontier target.
``mpe simple_spread``
    ``mpe2.simple_spread_v4.parallel_env(N=4, continuous_actions=True)`` with a long
    ``max_cycles`` (the ``mpe2`` package, where PettingZoo >= 1.25 moved MPE: ``pip install mpe2``);
    skipped with a note if it is not installed.

The target is >= 2,000 steps/s for ``troopers open``; the exit status is 0 when it is met.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any, Callable

import numpy as np

from troopers.env import parallel_env

TARGET = 2000.0  # env steps per second, 4 agents, 64 x 64 crops, 200 x 200 map
ROOMS = "gen:rooms:1:width_m=10:height_m=10"
CITY = "gen:city:3:nx=96:ny=96:nz=32"


def _velocity_actions(env: Any, rng: np.random.Generator, n: int) -> list[dict[str, np.ndarray]]:
    out = []
    for _ in range(n):
        out.append({a: rng.uniform(env.action_space(a).low, env.action_space(a).high).astype(np.float32)
                    for a in env.possible_agents})
    return out


def _discrete_actions(env: Any, rng: np.random.Generator, n: int) -> list[dict[str, int]]:
    return [{a: int(rng.integers(env.action_space(a).n)) for a in env.possible_agents} for _ in range(n)]


def _first_choice(env: Any, rng: np.random.Generator, n: int) -> list[dict[str, int]]:
    return [dict.fromkeys(env.possible_agents, 0) for _ in range(n)]


Picker = Callable[[Any, np.random.Generator, int], list]


def steps_per_second(make: Callable[[], Any], steps: int, seed: int, pick: Picker = _velocity_actions) -> tuple[float, int]:
    """Env steps per second over ``steps`` steps (resets included), and the episodes started."""
    env = make()
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    for actions in pick(env, rng, 50):  # warm-up: compiled kernels, caches
        if not env.agents:
            env.reset()
        env.step({a: actions[a] for a in env.agents})
    plan = pick(env, rng, steps)
    env.reset(seed=seed)
    episodes = 1
    t0 = time.perf_counter()
    for actions in plan:
        if not env.agents:
            env.reset()
            episodes += 1
        env.step({a: actions[a] for a in env.agents})
    return steps / (time.perf_counter() - t0), episodes


def _mpe() -> Callable[[], Any] | None:
    try:
        from mpe2 import simple_spread_v4
    except ImportError:
        return None
    return lambda: simple_spread_v4.parallel_env(N=4, continuous_actions=True, max_cycles=10**9)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=5000, help="timed steps per configuration")
    ap.add_argument("--repeats", type=int, default=3, help="timings per configuration (the best is kept)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    long = 10**6  # steps: episodes end by exploring the map, not by the time limit
    def frontier() -> Any:
        return parallel_env(map=ROOMS, robots=4, crop=64, max_steps=long, action="frontier")

    configs: list[tuple[str, Callable[[], Any] | None, Picker]] = [
        ("troopers open", lambda: parallel_env(map="open", robots=4, crop=64, max_steps=long), _velocity_actions),
        ("troopers rooms", lambda: parallel_env(map=ROOMS, robots=4, crop=64, max_steps=long), _velocity_actions),
        ("troopers rooms individual",
         lambda: parallel_env(map=ROOMS, robots=4, crop=64, max_steps=long, reward="individual"), _velocity_actions),
        ("troopers rooms frontier", frontier, _discrete_actions),
        ("troopers rooms frontier 0", frontier, _first_choice),
        ("troopers city", lambda: parallel_env(map=CITY, robots=4, crop=16, max_steps=long), _velocity_actions),
        ("troopers city frontier 0",
         lambda: parallel_env(map=CITY, robots=4, crop=16, max_steps=long, action="frontier"), _first_choice),
        ("mpe simple_spread (N=4)", _mpe(), _velocity_actions),
    ]
    print(f"env steps per second: 4 agents, best of {args.repeats} x {args.steps} steps, seed {args.seed}")
    print(f"{'configuration':<28} {'steps/s':>10} {'episodes':>9}")
    results: dict[str, float] = {}
    for name, make, pick in configs:
        if make is None:
            print(f"{name:<28} {'skipped':>10}  (pip install mpe2)")
            continue
        best, episodes = 0.0, 0
        for _ in range(args.repeats):
            rate, episodes = steps_per_second(make, args.steps, args.seed, pick)
            best = max(best, rate)
        results[name] = best
        print(f"{name:<28} {best:10.0f} {episodes:9d}")
    ok = results["troopers open"] >= TARGET
    print(f"target >= {TARGET:.0f} steps/s (troopers open): {'PASS' if ok else 'FAIL'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
