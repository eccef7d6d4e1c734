"""Draw ``docs/example.png``, the README's figure: the paper's fig. 3 scene, seed 1, with and
without leaders (``python docs/example.py``)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from troopers import load_scenario, run_scenario  # noqa: E402
from troopers.viz import plot_coverage, plot_map  # noqa: E402

HERE = Path(__file__).resolve().parent

if __name__ == "__main__":
    scenario = load_scenario(HERE.parent / "scenarios" / "paper-fig3.toml").replace(seed=1)
    leader = run_scenario(scenario)
    field = run_scenario(scenario.replace(strategy="field"))
    fig, axes = plt.subplots(1, 3, figsize=(13.5, 4.4), gridspec_kw={"width_ratios": [1, 1, 1.25]})
    plot_map(leader, ax=axes[0])
    plot_map(field, ax=axes[1])
    plot_coverage(leader, ax=axes[2], label="leader")
    plot_coverage(field, ax=axes[2], label="field (no leader)")
    axes[2].set_title("explored over time (paper fig. 3 scene, seed 1)", fontsize=9)
    fig.tight_layout()
    fig.savefig(HERE / "example.png", dpi=80)
    print(f"leader: {leader.termination} at {leader.sim_time:g} s; field: {field.termination} "
          f"{100 * field.explored_fraction:.0f} % at {field.sim_time:g} s")
