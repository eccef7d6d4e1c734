"""Strategies written elsewhere: registered by the decorator, loaded as plugins or entry points,
and accepted everywhere a strategy name is (scenario files, run, compare, sweep)."""

from __future__ import annotations

import csv
import importlib.metadata
import json
import re
from pathlib import Path

import pytest

import troopers
from troopers.cli import main
from troopers.errors import ScenarioError
from troopers.policies import make_policy, registry, strategy_names

pytestmark = pytest.mark.slow  # the fast tier (pytest -m "not slow") leaves these out: CONTRIBUTING.md

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "gain_frontier.py"
SCENARIO = ROOT / "examples" / "gain.toml"


def test_a_plugin_strategy_runs_from_the_command_line(tmp_path):
    out = tmp_path / "run"
    assert main(["run", "--plugin", str(EXAMPLE), "--strategy", "gain", "--map", "open", "--robots", "2",
                 "--start", "1,1", "--t-max", "30", "--out", str(out), "--quiet", "--no-figures"]) == 0
    assert json.loads((out / "summary.json").read_text())["strategy"] == "gain"
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["scenario"]["plugins"] == [str(EXAMPLE)]


def test_a_plugin_named_in_a_scenario_file_runs(tmp_path):
    out = tmp_path / "run"
    assert main(["run", str(SCENARIO), "--t-max", "20", "--out", str(out), "--quiet", "--no-figures"]) == 0
    assert json.loads((out / "summary.json").read_text())["strategy"] == "gain"


@pytest.mark.parametrize("strategy_table, message", [
    ('plugin = "gain_frontier.py"\nname = "gain"\nbeta = 1.0', "strategy 'gain' has no parameter 'beta'; its parameters: spacing"),
    ('plugin = "gain_frontier.py"\nname = "gain"\nspacing = -2.0', "spacing = -2.0: must be > 0"),
    ('plugin = "missing.py"\nname = "gain"', "plugin missing.py: no such file"),
    ('plugin = "broken.py"\nname = "gain"', "plugin .*broken.py: importing it failed: ZeroDivisionError"),
    ('plugin = 5\nname = "gain"', "strategy.plugin = \\(5,\\): must be a file or module name"),
    ('name = "nobody"', "strategy.name = 'nobody': unknown"),
    ('plugin = "troopers_test_broken_module"\nname = "gain"',
     "plugin troopers_test_broken_module: importing it failed: ZeroDivisionError"),
    ('plugin = "exits.py"\nname = "gain"', r"plugin .*exits.py: importing it failed: it called sys.exit\(5\)"),
    ('plugin = "troopers_test_exiting_module"\nname = "gain"',
     r"plugin troopers_test_exiting_module: importing it failed: it called sys.exit\(5\)"),
    ('plugin = "troopers_test_no_such_module"\nname = "gain"', "plugin troopers_test_no_such_module: cannot import it"),
])
def test_bad_plugins_and_parameters_get_one_clear_message(tmp_path, capsys, monkeypatch, strategy_table, message):
    (tmp_path / "gain_frontier.py").write_text(EXAMPLE.read_text())
    (tmp_path / "broken.py").write_text("1 / 0\n")
    (tmp_path / "exits.py").write_text("import sys\nsys.exit(5)\n")
    (tmp_path / "troopers_test_broken_module.py").write_text("1 / 0\n")  # plugins given as module names
    (tmp_path / "troopers_test_exiting_module.py").write_text("import sys\nsys.exit(5)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    path = tmp_path / "bad.toml"
    path.write_text(f'[map]\nsource = "open"\n\n[strategy]\n{strategy_table}\n')
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert re.search(message, " ".join(err.split())), err
    assert "Traceback" not in err and not out.exists()


def test_a_plugin_strategy_runs_in_a_sweep_of_worker_processes(tmp_path):
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(f'scenario = "{SCENARIO}"\nseeds = 2\n\n[set]\nt_max = 15.0\n\n'
                     '[vary]\n"strategy.name" = ["gain", "nearest"]\n')
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "--workers", "2", "--out", str(out), "--quiet"]) == 0
    rows = list(csv.DictReader((out / "runs.csv").open()))
    assert sorted(r["strategy"] for r in rows) == ["gain", "gain", "nearest", "nearest"]
    assert {r["status"] for r in rows} == {"ok"}


def test_compare_takes_a_plugin(tmp_path):
    out = tmp_path / "cmp"
    assert main(["compare", str(SCENARIO), "--strategies", "gain,nearest", "--seeds", "1", "--workers", "1",
                 "--out", str(out), "--quiet"]) == 0
    assert "gain" in (out / "comparison.md").read_text()


def test_the_decorator_registers_and_refuses_a_taken_name():
    @troopers.register_strategy("test-still")
    class Still:
        name = "test-still"

        def reset(self, view, rng):
            pass

        def act(self, view):
            return troopers.Action(follow=view.active & False)

    assert "test-still" in strategy_names()
    r = troopers.run_scenario(troopers.Scenario(map="open", robots=1, strategy="test-still", t_max=8.0))
    assert r.termination == "stalled" and r.path_length_total == 0.0
    with pytest.raises(ScenarioError, match="already registered"):
        troopers.register_strategy("test-still")(type("Other", (), {}))
    with pytest.raises(ScenarioError, match="lower case"):
        troopers.register_strategy("Bad Name")
    with pytest.raises(ScenarioError, match="no reset"):
        troopers.register_strategy("test-not-a-policy")(lambda: object())
        make_policy("test-not-a-policy")


class _EntryPoint:
    def __init__(self, name: str, value: str, load):
        self.name, self.value, self._load = name, value, load

    def load(self):
        return self._load()


def test_entry_points_register_installed_strategies_and_report_broken_ones(monkeypatch):
    class FromPackage(troopers.policies.PlannedTeam):
        name = "test-packaged"

    def boom():
        raise ImportError("no module named nowhere")

    eps = [_EntryPoint("test-packaged", "pkg.mod:FromPackage", lambda: FromPackage),
           _EntryPoint("test-broken", "nowhere:X", boom)]
    monkeypatch.setattr(importlib.metadata, "entry_points",
                        lambda group: eps if group == registry.ENTRY_POINT_GROUP else [])
    monkeypatch.setattr(registry, "_entry_points_loaded", False)
    with pytest.warns(RuntimeWarning, match="test-broken"):
        names = strategy_names()
    assert "test-packaged" in names and "test-broken" not in names
    assert make_policy("test-packaged").name == "test-packaged"
    with pytest.raises(ScenarioError, match="entry point test-broken = 'nowhere:X' failed to load: ImportError"):
        make_policy("test-broken")


def test_the_documented_example_is_the_example_file():
    doc = (ROOT / "docs" / "strategies.md").read_text()
    assert EXAMPLE.read_text() in doc


def test_reproduce_reports_an_added_strategy_beside_the_papers(tmp_path, capsys):
    out = tmp_path / "rep"
    assert main(["reproduce", "--seeds", "1", "--t-max", "10", "--workers", "2", "--also", "gain",
                 "--plugin", str(EXAMPLE), "--out", str(out), "--quiet"]) == 0
    assert "| `gain` |" in (out / "report.md").read_text()
    assert main(["reproduce", "--also", "nobody", "--out", str(tmp_path / "x")]) == 2
    assert "--also: unknown strategy 'nobody'" in capsys.readouterr().err and not (tmp_path / "x").exists()
