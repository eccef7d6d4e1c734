"""Cross-entropy search over a linear velocity policy on ``troopers.env.parallel_env``: numpy only, CPU.

Every robot runs the same policy (parameter sharing) on its own observation::

    features f = [pooled crop (occupied, unknown, frontier; a 4 x 4 grid of block means),
                  velocity / v_max, 1]
    action   v = v_max * tanh(W f)                 (W: 2 x len(f))

The cross-entropy method (Rubinstein 1999) keeps a Gaussian over ``W``: each iteration draws a
population, scores each member by its return on the same fixed seeds (common random numbers),
and refits the mean and the standard deviation to the best ``elite`` fraction. An episode's
return is the sum over steps of the agents' mean reward (the shared reward: newly explored area
[m^2], less the penalty for blocked moves).

Run::

    python examples/cem_linear_policy.py                      # about a minute
    python examples/cem_linear_policy.py --iterations 5 --population 8 --max-steps 60

It prints, per iteration, the population's mean return, the elite's mean return and the return of
the current mean ``W``.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import numpy as np

from troopers.env import TroopersParallelEnv, parallel_env

POOL = 4  # the crop is pooled into POOL x POOL blocks per channel
CHANNELS = (1, 2, 3)  # occupied, unknown, frontier (troopers.env.observe.CHANNELS)


def features(obs: dict[str, np.ndarray], v_max: float) -> np.ndarray:
    """The feature vector of one agent's observation."""
    m = obs["map"][list(CHANNELS)].astype(np.float64)
    c, s, _ = m.shape
    b = s // POOL
    pooled = m[:, : b * POOL, : b * POOL].reshape(c, POOL, b, POOL, b).mean(axis=(2, 4))
    return np.concatenate([pooled.ravel(), obs["velocity"] / v_max, [1.0]])


def n_features() -> int:
    return len(CHANNELS) * POOL * POOL + 3


def episode_return(env: TroopersParallelEnv, weights: np.ndarray, seed: int) -> float:
    """The return of the linear policy ``weights`` (2 x n_features) in one episode."""
    v_max = float(env.action_space(env.possible_agents[0]).high[0])
    obs, _ = env.reset(seed=seed)
    total = 0.0
    while env.agents:
        actions = {a: (v_max * np.tanh(weights @ features(obs[a], v_max))).astype(np.float32) for a in env.agents}
        obs, rewards, _, _, _ = env.step(actions)
        total += float(np.mean(list(rewards.values())))
    return total


@dataclass
class Iteration:
    """One iteration's scores."""

    population_mean: float
    elite_mean: float
    mean_policy: float


def cem(env: TroopersParallelEnv, iterations: int = 10, population: int = 16, elite: float = 0.25, sigma: float = 1.0,
        seeds: tuple[int, ...] = (0, 1), rng_seed: int = 0, verbose: bool = False) -> list[Iteration]:
    """Run the cross-entropy method; returns the scores of every iteration."""
    rng = np.random.default_rng(rng_seed)
    shape = (2, n_features())
    mean = np.zeros(shape)
    std = np.full(shape, sigma)
    n_elite = max(2, int(round(elite * population)))
    history = []
    for it in range(iterations):
        samples = mean + std * rng.standard_normal((population, *shape))
        scores = np.array([np.mean([episode_return(env, w, s) for s in seeds]) for w in samples])
        best = samples[np.argsort(scores)[::-1][:n_elite]]
        mean = best.mean(axis=0)
        std = best.std(axis=0) + 0.05 * sigma  # a floor keeps the search from collapsing early
        scored = Iteration(float(scores.mean()), float(np.sort(scores)[::-1][:n_elite].mean()),
                           float(np.mean([episode_return(env, mean, s) for s in seeds])))
        history.append(scored)
        if verbose:
            print(f"{it:4d} {scored.population_mean:12.3f} {scored.elite_mean:10.3f} {scored.mean_policy:12.3f}")
    return history


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--map", default="paper-fig3")
    ap.add_argument("--robots", type=int, default=2)
    ap.add_argument("--crop", type=int, default=32)
    ap.add_argument("--max-steps", type=int, default=150)
    ap.add_argument("--iterations", type=int, default=10)
    ap.add_argument("--population", type=int, default=16)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    args = ap.parse_args(argv)
    env = parallel_env(map=args.map, robots=args.robots, crop=args.crop, max_steps=args.max_steps)
    print(f"CEM, linear policy, {args.robots} robots on {args.map}, {args.max_steps} steps, seeds {args.seeds}")
    print(f"{'iter':>4} {'population':>12} {'elite':>10} {'mean policy':>12}   (returns: explored m^2)")
    cem(env, args.iterations, args.population, seeds=tuple(args.seeds), verbose=True)


if __name__ == "__main__":
    main()
