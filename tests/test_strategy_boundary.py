"""The checked boundary between strategies and the simulator: every action a strategy returns is
checked at the step (type, shapes, dtypes, finite values, robot ids, way points inside the map),
and a strategy's own exception is one error naming the strategy, its file and the step; in run,
compare and sweep alike. A misbehaving strategy can neither hang a run nor make it differ from
one run to the next."""

from __future__ import annotations

import csv
import math
import time

import numpy as np
import pytest

import troopers
from troopers import Scenario, StrategyError, run_scenario
from troopers.cli import main
from troopers.segment import NO_HIT, segment_hit

THIS_FILE = __file__


def _follow_none(view):
    return np.zeros(view.n_robots, dtype=bool)


# what a misbehaving strategy returns, and what the error says (the strategy name and this file lead every message)
BAD_ACTIONS = {
    "none": (lambda view: None, "returned None, not a Action"),
    "text": (lambda view: "go north", "returned 'go north', not a Action"),
    "follow_short": (lambda view: troopers.Action(follow=np.zeros(1, bool)), r"follow must be a bool array of shape \(3,\)"),
    "follow_int": (lambda view: troopers.Action(follow=np.zeros(3, np.int64)), "follow must be a bool array .* dtype int64"),
    "follow_list": (lambda view: troopers.Action(follow=[False] * 3), "follow must be a bool array .* got list"),
    "force_short": (lambda view: troopers.Action(follow=_follow_none(view), force=np.zeros((1, 2))),
                    r"force must be a float array of shape \(3, 2\) .* got an array of shape \(1, 2\)"),
    "force_3d": (lambda view: troopers.Action(follow=_follow_none(view), force=np.zeros((3, 3))),
                 r"force must be a float array of shape \(3, 2\)"),
    "force_nan": (lambda view: troopers.Action(follow=_follow_none(view), force=np.array([[0, 0], [math.nan, 0], [0, 0]])),
                  r"force holds a NaN or an infinite value \(robot 1\)"),
    "path_robot_99": (lambda view: troopers.Action(follow=view.active.copy(), paths={99: np.zeros((1, 2))}),
                      "paths names robot 99; the robots are 0-2"),
    "path_shape": (lambda view: troopers.Action(follow=view.active.copy(), paths={0: np.zeros((2, 3))}),
                   r"the path of robot 0 must be a Route or a float array of shape \(k, 2\)"),
    "path_nan": (lambda view: troopers.Action(follow=view.active.copy(), paths={0: np.array([[math.nan, 1.0]])}),
                 "way point 0 of robot 0's path lies outside the map"),
    "path_outside": (lambda view: troopers.Action(follow=view.active.copy(), paths={1: np.array([[1.0, 1.0], [500.0, 1.0]])}),
                     "way point 1 of robot 1's path lies outside the map"),
    "paths_list": (lambda view: troopers.Action(follow=view.active.copy(), paths=[np.zeros((1, 2))]),
                   "paths must be a dict of robot -> way points, got list"),
    "roles_7": (lambda view: troopers.Action(follow=_follow_none(view), roles=np.full(3, 7)),
                r"roles must be 0 \(trooper\) or 1 \(leader\), got \[7\]"),
    "damping_nan": (lambda view: troopers.Action(follow=_follow_none(view), force=np.zeros((3, 2)), damping=math.nan),
                    "damping must be a finite number"),
    "raises": (lambda view: 1 / 0, "raised ZeroDivisionError at step 1 .*: division by zero"),
}


def _register(name, act, reset=None):
    @troopers.register_strategy(name)
    class Misbehaving:
        def __init__(self):
            self.name = name

        def reset(self, view, rng):
            if reset is not None:
                reset()

        def act(self, view):
            return act(view)

    return Misbehaving


for _key, (_act, _) in BAD_ACTIONS.items():
    _register(f"bad-{_key}", _act)
_register("bad-reset", lambda view: None, reset=lambda: {}["missing"])


def _scenario(strategy: str) -> Scenario:
    return Scenario(map="open", robots=3, starts=((1.0, 1.0),), strategy=strategy, t_max=3.0)


@pytest.mark.parametrize("key", sorted(BAD_ACTIONS))
def test_a_bad_action_is_one_error_naming_the_strategy_its_file_and_the_step(key):
    message = BAD_ACTIONS[key][1]
    with pytest.raises(StrategyError) as caught:
        run_scenario(_scenario(f"bad-{key}"))
    text = str(caught.value)
    assert text.startswith(f"strategy 'bad-{key}' ({THIS_FILE}) ")
    assert "step 1 (t = 0 s)" in text
    import re

    assert re.search(message, text), text


def test_a_strategy_that_raises_in_reset_is_named():
    with pytest.raises(StrategyError, match=r"strategy 'bad-reset' .* raised KeyError at reset: 'missing'"):
        run_scenario(_scenario("bad-reset"))


def test_a_nan_way_point_cannot_hang_the_compiled_traversal():
    """The compiled segment traversal makes a bounded number of steps whatever its end points
    (the way-point check above stops a NaN earlier; this is the kernel's own guarantee)."""
    grid = np.zeros((50, 50), dtype=np.int8)
    start = time.perf_counter()
    for end in ((math.nan, 3.0), (3.0, math.nan), (math.nan, math.nan), (math.inf, 3.0), (-math.inf, math.inf)):
        t, axis, cx, cy = segment_hit(grid, 2.5, 2.5, end[0], end[1], False, 1e-9)
        assert t == NO_HIT or 0.0 <= t <= 1.0
    assert time.perf_counter() - start < 60.0  # (a hang would never return; this only bounds the test)


def test_a_bad_plugin_strategy_gets_one_line_and_exit_2_from_run(tmp_path, capsys):
    plugin = tmp_path / "nanpath.py"
    plugin.write_text("import numpy as np\nimport troopers\n\n"
                      "@troopers.register_strategy('nanpath')\nclass NanPath:\n    name = 'nanpath'\n"
                      "    def reset(self, view, rng):\n        pass\n"
                      "    def act(self, view):\n"
                      "        return troopers.Action(follow=view.active.copy(), paths={0: np.array([[np.nan, 1.0]])})\n")
    out = tmp_path / "run"
    assert main(["run", "--plugin", str(plugin), "--strategy", "nanpath", "--map", "open", "--robots", "2",
                 "--start", "1,1", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert f"strategy 'nanpath' ({plugin}) at step 1 (t = 0 s): way point 0 of robot 0's path lies outside the map" in " ".join(err.split())
    assert not out.exists()


def test_compare_with_workers_records_a_failing_strategy_as_error_rows(tmp_path, capsys):
    plugin = tmp_path / "late.py"  # fails at t = 1 s: its first runs' steps are fine
    plugin.write_text("import numpy as np\nimport troopers\n\n"
                      "@troopers.register_strategy('late')\nclass Late:\n    name = 'late'\n"
                      "    def reset(self, view, rng):\n        pass\n"
                      "    def act(self, view):\n"
                      "        if view.t >= 1.0:\n            raise RuntimeError('out of ideas')\n"
                      "        return troopers.Action(follow=np.zeros(view.n_robots, bool))\n")
    scenario = tmp_path / "s.toml"
    scenario.write_text('t_max = 6.0\n\n[map]\nsource = "open"\n\n[team]\nrobots = 2\nstart = [1.0, 1.0]\n')
    out = tmp_path / "cmp"
    rc = main(["compare", str(scenario), "--plugin", str(plugin), "--strategies", "nearest,late", "--seeds", "2", "--workers", "2",
               "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 0, err
    assert "Traceback" not in err
    assert "2 of 4 runs failed" in err and "strategy 'late'" in err and "out of ideas" in err
    with open(out / "runs.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert sorted((r["strategy"], r["status"]) for r in rows) == [("late", "error"), ("late", "error"),
                                                                   ("nearest", "ok"), ("nearest", "ok")]
    assert all("out of ideas" in r["error"] for r in rows if r["status"] == "error")
    assert "nearest" in (out / "comparison.md").read_text()


def test_compare_where_every_run_fails_exits_2_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["compare", "--strategies", "bad-raises", "--seeds", "1", "--workers", "1", "--out", str(out),
                 "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "every run failed" in err and "strategy 'bad-raises'" in err and "Traceback" not in err
    assert not out.exists()


def test_a_plugin_strategy_gives_bit_identical_runs():
    """The example plugin, run three times on one seed: the same trajectories to the bit."""
    from pathlib import Path

    example = Path(__file__).resolve().parents[1] / "examples" / "gain_frontier.py"
    sc = Scenario(map="paper-fig3", robots=3, strategy="gain", plugins=(str(example),), t_max=15.0, seed=4)
    runs = [run_scenario(sc).trajectories_csv() for _ in range(3)]
    assert runs[0] == runs[1] == runs[2]
