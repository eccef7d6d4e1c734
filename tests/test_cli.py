"""The `troopers run` command as a user runs it: outputs, and bad input -> exit code 2."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from troopers.cli import main

SUMMARY_KEYS = {"strategy", "seed", "robots", "termination", "sim_time", "steps", "explored_fraction",
                "t_50", "t_90", "t_99", "t_complete", "path_length", "overlap_rate", "stalls",
                "role_changes", "wall_contacts", "wall_clock_s"}


def test_run_writes_summary_and_coverage(tmp_path):
    out = tmp_path / "run"
    assert main(["run", "--map", "open", "--robots", "2", "--start", "1,1", "--out", str(out), "--quiet", "--no-figures"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert SUMMARY_KEYS <= set(summary)
    assert summary["termination"] == "complete" and len(summary["path_length"]) == 2
    lines = (out / "coverage.csv").read_text().splitlines()
    assert lines[0] == "t,explored_fraction" and len(lines) == summary["steps"] + 2


def test_json_output_and_seed_reproducibility(tmp_path, capsys):
    args = ["run", "--map", "open", "--robots", "2", "--start", "1,1", "--seed", "3", "--json", "--no-figures"]
    assert main(args + ["--out", str(tmp_path / "a")]) == 0
    a = json.loads(capsys.readouterr().out)
    assert main(args + ["--out", str(tmp_path / "b")]) == 0
    b = json.loads(capsys.readouterr().out)
    a.pop("wall_clock_s"), b.pop("wall_clock_s")
    assert a == b


@pytest.mark.parametrize(
    "args, message",
    [
        (["--map", "no/such/map.yaml"], "not found"),
        (["--map", "nonexistent-builtin"], "unknown"),
        (["--start", "0.01,0.01"], "inside a wall"),
        (["--start", "1,1", "--sensor-range", "-1"], "sensor_range"),
        (["--start", "1,1", "--sensor-range", "0"], "sensor_range"),
        (["--strategy", "teleport"], "unknown"),
        (["--start", "abc"], "X,Y"),
        (["--robots", "0"], "robots"),
        (["--dt", "-0.1"], "dt"),
    ],
)
def test_bad_input_exits_2_with_one_message_and_writes_nothing(tmp_path, capsys, args, message):
    out = tmp_path / "out"
    assert main(["run", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not out.exists()


def test_malformed_map_file(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("image: [unclosed\n")
    assert main(["run", "--map", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "bad.yaml" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_scenario_unknown_key_is_an_error(tmp_path, capsys):
    sc = tmp_path / "s.toml"
    sc.write_text('[team]\nrobots = 2\nsensor_rang = 2.0\n')
    assert main(["run", str(sc), "--out", str(tmp_path / "o")]) == 2
    assert "team.sensor_rang" in capsys.readouterr().err


def test_scenario_value_error_names_file_and_key(tmp_path, capsys):
    sc = tmp_path / "s.toml"
    sc.write_text('[team]\nsensor_range = -1\n')
    assert main(["run", str(sc), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "s.toml" in err and "team.sensor_range = -1" in err and "must be a number > 0 (m)" in err


def test_console_script_exit_code(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "troopers.cli", "run", "--robots", "-3", "--out", str(tmp_path / "x")],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "robots" in proc.stderr and "Traceback" not in proc.stderr


def test_maps_commands(tmp_path, capsys):
    from troopers.maps import load_map

    assert main(["maps", "list"]) == 0
    assert "paper-fig3" in capsys.readouterr().out
    assert main(["maps", "generate", "rooms", "--seed", "2", "--out", str(tmp_path / "r.yaml")]) == 0
    g = load_map(str(tmp_path / "r.yaml"))
    assert main(["maps", "convert", str(tmp_path / "r.yaml"), str(tmp_path / "c.yaml")]) == 0
    assert (load_map(str(tmp_path / "c.yaml")).occupied == g.occupied).all()
    pytest.importorskip("matplotlib")
    assert main(["maps", "show", "office", "--out", str(tmp_path / "o.png")]) == 0
    assert (tmp_path / "o.png").read_bytes()[:4] == b"\x89PNG"
    assert main(["maps", "generate", "blob", "--out", str(tmp_path / "x.yaml")]) == 2
    assert not (tmp_path / "x.yaml").exists()
