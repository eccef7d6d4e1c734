"""The one declaration of the scenario settings: everything derived from it agrees with it, files
round-trip, and the one override rule."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from troopers import Scenario
from troopers.cli import main
from troopers.errors import ScenarioError
from troopers.params import SimConfig
from troopers.scenario import DEFAULT_SCENARIO, load_scenario, overrides_of_paths, scenario_toml
from troopers.schema import SETTINGS, SIM_SETTINGS, page_with_table

from .test_fuzz import fuzz

DOCS = Path(__file__).resolve().parents[1] / "docs" / "parameters.md"


def test_the_committed_parameters_page_is_the_generated_one():
    page = DOCS.read_text(encoding="utf-8")
    assert page == page_with_table(page), "run: python -m troopers.schema docs/parameters.md"
    for s in SETTINGS:
        assert f"| `{s.name}` | `{s.path}` |" in page


def test_scenario_and_config_fields_are_the_declared_settings():
    assert [f.name for f in dataclasses.fields(Scenario)] == [s.name for s in SETTINGS] + ["params", "source"]
    assert [f.name for f in dataclasses.fields(SimConfig)] == [s.name for s in SIM_SETTINGS]
    for s in SETTINGS:
        assert getattr(DEFAULT_SCENARIO, s.name) == s.default, s.name
    assert load_scenario("default") == DEFAULT_SCENARIO  # the shipped default file is the declared defaults


def test_every_setting_with_a_flag_is_an_option_and_all_are_in_the_help(capsys):
    assert main(["run", "--help"]) == 0
    text = capsys.readouterr().out
    for s in SETTINGS:
        assert s.name in text  # in the list of --set
        if s.flag:
            assert s.flag in text, s.flag


def test_a_bad_value_names_the_path_and_what_is_allowed():
    for name, value, says in [("robots", 0, "team.robots = 0: must be an integer >= 1"),
                              ("link_loss", 1.0, "team.link_loss = 1.0: must be a number >= 0 and < 1"),
                              ("t_max", math.inf, "t_max = inf: must be finite"),
                              ("walls_block_links", 1, "team.walls_block_links = 1: must be true or false"),
                              ("kinematics", "car", "must be one of holonomic, unicycle"),
                              ("losses", ((0, -1.0),), "faults.losses: robot 0 at t = -1.0: the time must be")]:
        with pytest.raises(ScenarioError, match=says.replace("(", r"\(").replace(")", r"\)").replace(".", r"\.")):
            Scenario(**{name: value})


def _valid_values():
    """Values of the settings that make a valid planar scenario on a small built-in map."""
    return st.fixed_dictionaries({}, optional={
        "seed": st.integers(0, 2**31), "t_max": st.floats(1.0, 1e4), "stall_time": st.floats(0.5, 60),
        "stall_distance": st.floats(0.01, 2), "robots": st.integers(1, 6), "spread": st.floats(0.1, 3),
        "sensor_range": st.floats(0.5, 10), "sensor": st.sampled_from(["omni", "cone:90", "cone:17.5"]),
        "kinematics": st.sampled_from(["holonomic", "unicycle"]), "turn_rate": st.sampled_from([30.0, 90.0, math.inf]),
        "comm_range": st.sampled_from([3.0, 12.5, math.inf]), "link_loss": st.floats(0, 0.9),
        "walls_block_links": st.booleans(), "losses": st.lists(st.tuples(st.integers(0, 5), st.floats(0, 100)),
                                                               max_size=3).map(tuple),
        "strategy": st.sampled_from(["leader", "field", "nearest", "utility", "random"]),
        "resolution": st.sampled_from([None, 0.05, 0.1]),
        "starts": st.sampled_from([(), ((1.0, 1.0),), ((0.5, 2.25),)]),
    })


@fuzz(60)
@given(values=_valid_values())
def test_any_valid_scenario_written_to_toml_reads_back_equal(tmp_path_factory, values):
    sc = Scenario(map="open", **values)
    path = tmp_path_factory.mktemp("toml") / "s.toml"
    path.write_text(scenario_toml(sc, header=["a header line"]), encoding="utf-8")
    assert load_scenario(path) == sc


def test_a_written_scenario_keeps_sensor_kinematics_turn_rate_and_parameters(tmp_path):
    sc = Scenario(map="open", sensor="cone:90", kinematics="unicycle", turn_rate=45.0, spread=0.5,
                  strategy="leader", params=(("k_att", 1.5), ("r_lead", 5.0)), losses=((1, 3.0),))
    (tmp_path / "s.toml").write_text(scenario_toml(sc), encoding="utf-8")
    back = load_scenario(tmp_path / "s.toml")
    assert (back.sensor, back.kinematics, back.turn_rate, back.spread, back.params, back.losses) == \
        ("cone:90", "unicycle", 45.0, 0.5, (("k_att", 1.5), ("r_lead", 5.0)), ((1, 3.0),))


def test_the_override_rule():
    base = Scenario(map="paper-fig2", starts=((2.0, 2.0),), strategy="leader", params=(("r_lead", 5.0),))
    assert base.with_overrides({"robots": 4}).starts == ((2.0, 2.0),)  # the same map keeps its start
    assert base.with_overrides({"map": "open"}).starts == ()  # a new map: its most open point
    assert base.with_overrides({"map": "open", "starts": [[1, 1]]}).starts == ((1.0, 1.0),)
    assert base.with_overrides({"strategy": "field"}).params == ()  # a new strategy drops the old parameters
    assert base.with_overrides({"k_att": 2.0}).params == (("k_att", 2.0), ("r_lead", 5.0))
    city = Scenario().with_overrides({"map": "gen:city:1:nx=40:ny=40:nz=12"})
    assert city.sensor_range == 10.0 and city.is_3d  # a 3-D scene takes its own sensor range ...
    assert Scenario().with_overrides({"map": "gen:city:1:nx=40:ny=40:nz=12", "sensor_range": 4.0}).sensor_range == 4.0
    assert city.with_overrides({"map": "open"}).sensor_range == 2.0  # ... and back
    with pytest.raises(ScenarioError, match="strategy 'leader' has no parameter 'colour'"):
        base.with_overrides({"colour": 1})
    with pytest.raises(ScenarioError, match="team.robots = None"):
        base.with_overrides({"robots": None})  # None is a value, never "leave it"


def test_sweep_paths_map_to_setting_names():
    assert overrides_of_paths({"team.robots": 3, "team.start": [1, 2], "strategy.k_att": 2.0, "map.source": "cup"},
                              "here") == {"robots": 3, "starts": [[1, 2]], "k_att": 2.0, "map": "cup"}
    with pytest.raises(ScenarioError, match="here: unknown key team.colour"):
        overrides_of_paths({"team.colour": 1}, "here")


def test_reading_a_scenario_runs_no_plugin_code(tmp_path):
    plugin = tmp_path / "boom.py"
    plugin.write_text("raise RuntimeError('plugin code ran')\n", encoding="utf-8")
    sc = Scenario(strategy="mine", plugins=(str(plugin),))  # built and checked, not imported
    assert Scenario(**{f.name: getattr(sc, f.name) for f in dataclasses.fields(sc)}) == sc
    with pytest.raises(ScenarioError, match="boom.py"):
        sc.load_plugins()


def test_every_strategy_parameter_is_declared_with_the_code_default():
    """Each built-in strategy's parameters are in ``STRATEGY_PARAMETERS`` with the strategy listed
    and its default there; a bad value is refused naming it."""
    import inspect

    from troopers.fields import FieldParams
    from troopers.policies import BUILTIN_STRATEGIES, make_policy, strategy_parameters
    from troopers.schema import PARAMETER_BY_NAME

    field_defaults = {f.name: f.default for f in dataclasses.fields(FieldParams)}
    for name, factory in BUILTIN_STRATEGIES.items():
        own: dict = {}
        for cls in reversed(factory.__mro__):  # a subclass's default wins over its base's
            if "__init__" in vars(cls) and cls is not object:
                own.update({p.name: p.default for p in inspect.signature(cls.__init__).parameters.values()
                            if p.default is not inspect.Parameter.empty})
        for key in strategy_parameters(name):
            declared = PARAMETER_BY_NAME.get(key)
            assert declared is not None, f"{name}: parameter {key} is not declared"
            assert name in declared.used_by, f"{key}: {name} is not listed among its strategies"
            default = own.get(key, field_defaults.get(key))
            if not (name == "troopers" and key == "r_lead"):  # (troopers' own r_lead: its why says 3 m)
                assert default == declared.default, (name, key, default, declared.default)
    for declared in PARAMETER_BY_NAME.values():
        for name in declared.used_by:
            assert declared.name in strategy_parameters(name), (declared.name, name)
    with pytest.raises(ScenarioError, match="k_att"):
        make_policy("leader", k_att=-1.0)
