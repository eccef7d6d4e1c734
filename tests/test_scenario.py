"""Scenario files: every ready file loads; bad keys and values are named in the error."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

import troopers
from troopers import load_scenario
from troopers.cli import main
from troopers.errors import ScenarioError

SCENARIOS = sorted((Path(__file__).resolve().parents[1] / "scenarios").glob("*.toml"))


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_ready_scenarios_load(path):
    sc = load_scenario(path)
    assert sc.strategy == "leader" and sc.robots >= 3


def test_paper_scenarios_match_the_paper():
    by_name = {p.stem: load_scenario(p) for p in SCENARIOS}
    assert (by_name["paper-fig3"].robots, by_name["paper-fig3"].sensor_range) == (3, 2.5)
    assert (by_name["paper-fig4"].robots, by_name["paper-fig4"].sensor_range) == (4, 1.5)
    assert by_name["paper-fig4"].map == by_name["paper-fig3"].map  # figs. 3-4 share the scene
    assert by_name["paper-fig4"].starts != by_name["paper-fig3"].starts  # another deployment
    assert (by_name["paper-fig6"].robots, by_name["paper-fig6"].sensor_range) == (3, 2.0)


def write(tmp_path, text):
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    "text, message",
    [
        ("[strategy]\nname = 'leader'\nk_atr = 1\n", "no parameter 'k_atr'"),
        ("[faults]\nlosses = [[0]]\n", "faults.losses"),
        ("[faults]\nkill = 3\n", "faults.kill"),
        ("[team]\nrobots = 2.5\n", "team.robots = 2.5"),
        ("[team]\ncomm_range = -2\n", "team.comm_range"),
        ("[strategy]\nname = 'leader'\nrho0_obs = 2.0\n", "condition (4)"),
        ("seed = -1\n", "seed = -1"),
        ("speed = 3\n", "unknown key speed"),
        ("[team\n", "not valid TOML"),
    ],
)
def test_bad_scenarios_name_the_problem(tmp_path, text, message):
    with pytest.raises(ScenarioError) as err:
        load_scenario(write(tmp_path, text))
    assert message in str(err.value)


def test_faults_and_communication_from_a_file(tmp_path):
    sc = load_scenario(write(tmp_path, "[team]\ncomm_range = 8.0\n[faults]\nlosses = [[1, 12.5]]\n"))
    assert sc.comm_range == 8.0 and sc.losses == ((1, 12.5),)
    assert math.isinf(load_scenario(write(tmp_path, "[team]\ncomm_range = inf\n")).comm_range)


def test_cli_options_reach_the_strategy(tmp_path, capsys):
    import json

    args = ["run", "--map", "office", "--robots", "3", "--start", "1,1", "--no-figures", "--json"]
    assert main(args + ["--single-leader", "--losses", "2@4", "--out", str(tmp_path / "a")]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["leaders_max"] == 1 and s["events"] >= 1
    assert "4,lost,2," in (tmp_path / "a" / "events.csv").read_text()
    assert main(args + ["--comm-range", "2", "--r-lead", "2", "--rho0-rob", "1", "--rho0-obs", "0.3",
                        "--out", str(tmp_path / "b")]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["strategy"] == "leader" and s["termination"] == "complete"


def test_ready_scenarios_load_by_name_and_ship_with_the_package():
    from troopers.scenario import SCENARIOS_DIR, builtin_scenarios

    assert SCENARIOS_DIR.is_relative_to(Path(troopers.__file__).parent)
    assert {"default", "paper-fig2", "paper-fig3", "paper-fig4", "paper-fig6"} <= set(builtin_scenarios())
    fig4 = load_scenario("paper-fig4")
    assert fig4 == load_scenario(SCENARIOS_DIR / "paper-fig4.toml") and fig4.robots == 4 and fig4.sensor_range == 1.5
    with pytest.raises(ScenarioError, match="nor a ready scenario .*paper-fig2"):
        load_scenario("paper-fig9")
