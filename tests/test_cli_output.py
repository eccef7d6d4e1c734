"""What the command line prints and writes besides the summary: the files of a run, the help,
the version, and the notes it gives."""

from __future__ import annotations

import csv
import importlib.util
import json

import pytest

import troopers
from troopers.cli import _command, main
from troopers.params import R_LEAD

RUN = ["run", "--map", "open", "--robots", "2", "--start", "1,1", "--no-figures"]


def test_a_run_writes_trajectories_and_events_and_the_summary_counts_the_events(tmp_path):
    out = tmp_path / "run"
    assert main(RUN + ["--robots", "3", "--losses", "1@2", "--t-max", "6", "--out", str(out), "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    with open(out / "trajectories.csv") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == ["t", "robot", "x", "y", "role", "team", "heading_deg"]
    assert len(rows) == 3 * (summary["steps"] + 1)
    assert {r["role"] for r in rows} <= {"leader", "trooper"}
    lost = [r for r in rows if r["robot"] == "1" and float(r["t"]) > 2.0 + 1e-9]  # the steps after its loss
    assert lost and {r["team"] for r in lost} == {"-1"}  # a lost robot belongs to no sub-team
    with open(out / "events.csv") as f:
        events = list(csv.DictReader(f))
    assert list(events[0]) == ["t", "kind", "robot", "detail"]
    assert summary["events"] == len(events) and ["2", "lost", "1"] in [[e["t"], e["kind"], e["robot"]] for e in events]


def test_trajectories_are_written_in_chunks_that_make_the_same_file(tmp_path):
    from troopers.scenario import Scenario, run_scenario

    r = run_scenario(Scenario(map="open", robots=3, starts=((1.0, 1.0),), t_max=3.0))
    r.save(tmp_path)
    whole = (tmp_path / "trajectories.csv").read_text()
    assert whole == r.trajectories_csv() == "".join(r._trajectory_rows(rows_per_chunk=5))
    assert whole.count("\n") == 1 + 3 * (r.summary["steps"] + 1)


def test_a_result_saved_from_python_can_be_animated(tmp_path, capsys):
    if importlib.util.find_spec("matplotlib") is None:
        pytest.skip("needs matplotlib")
    troopers.run(map="open", robots=1, starts=((1.0, 1.0),), t_max=2.0).save(tmp_path)
    assert {"summary.json", "coverage.csv", "trajectories.csv", "events.csv", "manifest.json"} <= {
        p.name for p in tmp_path.iterdir()}
    assert main(["animate", str(tmp_path), "--frames", "3", "--out", str(tmp_path / "a.gif")]) == 0
    assert (tmp_path / "a.gif").stat().st_size > 0


def test_json_mode_says_on_stderr_where_the_files_went(tmp_path, capsys):
    assert main(RUN + ["--t-max", "2", "--json", "--out", str(tmp_path / "r")]) == 0
    captured = capsys.readouterr()
    json.loads(captured.out)  # stdout is the summary alone
    assert f"written to {tmp_path / 'r'}" in captured.err


def test_version(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"troopers {troopers.__version__}"


def _options(cmd):
    for param in cmd.params:
        if param.param_type_name == "option":
            yield cmd, param
    for sub in getattr(cmd, "commands", {}).values():
        yield from _options(sub)


def test_every_option_shows_its_default_and_no_flag_a_placeholder():
    for cmd, p in _options(_command()):
        if p.required or p.is_eager:  # --out of maps generate; --version
            continue
        single_false_flag = p.is_flag and not p.secondary_opts and p.default is False
        shown = isinstance(p.show_default, str) or (p.default is not None and not single_false_flag)
        assert shown, f"{cmd.name} {p.opts}: no default in its help"
        if p.is_flag:
            assert p.metavar == "", f"{cmd.name} {p.opts}: a flag shows a value placeholder"


def test_the_help_defaults_are_the_default_scenarios():
    """``--help`` shows the declared defaults; they are the built-in default scenario's (its file
    included; the strategies' own defaults are held to their declarations in test_schema)."""
    from troopers.cli import _shown_default
    from troopers.policies.leader import LeaderTroopers
    from troopers.scenario import DEFAULT_SCENARIO, load_scenario
    from troopers.schema import SETTINGS

    assert load_scenario("default") == DEFAULT_SCENARIO
    shown = {s.name: _shown_default(s) for s in SETTINGS}
    assert shown["map"] == DEFAULT_SCENARIO.map and shown["robots"] == str(DEFAULT_SCENARIO.robots)
    assert shown["starts"] == ",".join(f"{v:g}" for v in DEFAULT_SCENARIO.starts[0])
    assert shown["comm_range"] == "unlimited" and shown["t_max"] == f"{DEFAULT_SCENARIO.t_max:g}"
    assert R_LEAD == LeaderTroopers().r_lead


def test_help_is_rendered_for_every_command(capsys):
    for args in (["--help"], ["run", "--help"], ["compare", "--help"], ["maps", "generate", "--help"]):
        assert main(args) == 0
        text = capsys.readouterr().out
        assert "<bool>" not in text and "Usage" in text


def test_compares_table_is_not_wrapped_when_stdout_is_a_file(tmp_path, capsys):
    scenario = tmp_path / "s.toml"
    scenario.write_text('t_max = 20.0\n[map]\nsource = "open"\n[team]\nrobots = 2\nstart = [1.0, 1.0]\n')
    assert main(["compare", str(scenario), "--strategies", "nearest,random", "--seeds", "1", "--workers", "1",
                 "--out", str(tmp_path / "c")]) == 0
    out = capsys.readouterr().out
    table = [line for line in out.splitlines() if line.startswith("|")]
    assert table and all(line.endswith("|") for line in table)
    assert max(len(line) for line in table) > 80  # a row longer than a terminal's default width, on one line
    assert table == (tmp_path / "c" / "comparison.md").read_text().splitlines()[: len(table)]


def test_a_missing_matplotlib_note_names_the_extra(tmp_path, capsys, monkeypatch):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "matplotlib" else real(name, *a))
    assert main(RUN[:-1] + ["--t-max", "1", "--out", str(tmp_path / "r")]) == 0
    assert "pip install 'troopers[viz]'" in capsys.readouterr().err


def test_a_second_animation_says_it_replaced_the_first(tmp_path, capsys):
    if importlib.util.find_spec("matplotlib") is None:
        pytest.skip("needs matplotlib")
    args = RUN + ["--t-max", "1", "--animate", "--out", str(tmp_path / "r")]
    assert main(args) == 0
    first = capsys.readouterr().err
    assert "animation: " in first and "replaced" not in first
    assert main(args) == 0
    assert "replaced the earlier animation.gif" in capsys.readouterr().err


def test_maps_generate_takes_a_size(tmp_path):
    from troopers.maps import load_map

    out = tmp_path / "m.yaml"
    assert main(["maps", "generate", "rooms", "--seed", "3", "--width", "12", "--height", "10", "--resolution", "0.1",
                 "--out", str(out)]) == 0
    g = load_map(str(out))
    assert (g.width_m, g.height_m, g.resolution) == (12.0, 10.0, 0.1)
    assert g.shape == load_map("gen:rooms:3:width_m=12:height_m=10:resolution=0.1").shape


def test_a_run_writes_its_replay_page_and_recordings_where_asked(tmp_path, capsys):
    pytest.importorskip("mcap_ros2")
    pytest.importorskip("rerun")
    out, mcap, rrd = tmp_path / "r", tmp_path / "run.mcap", tmp_path / "run.rrd"
    assert main(RUN + ["--t-max", "2", "--html", "--record", str(mcap), "--rerun", str(rrd), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert f"replay page: {out / 'replay.html'}" in err and f"MCAP recording: {mcap}" in err
    assert f"Rerun recording: {rrd}" in err
    assert (out / "replay.html").read_text().lstrip().lower().startswith("<!doctype html")
    assert mcap.stat().st_size > 0 and rrd.stat().st_size > 0
    assert main(["replay", str(out), "--out", str(tmp_path / "again.html"), "--quiet"]) == 0
    assert (tmp_path / "again.html").stat().st_size > 0


@pytest.mark.parametrize("args, message", [
    (["--record", "run.txt"], "must end in .mcap"), (["--rerun", "run.mcap"], "must end in .rrd")])
def test_a_recording_needs_its_files_suffix(tmp_path, capsys, args, message):
    assert main(RUN + ["--out", str(tmp_path / "r")] + [args[0], str(tmp_path / args[1])]) == 2
    assert message in capsys.readouterr().err and not (tmp_path / "r").exists()


def test_replay_refuses_a_folder_that_is_no_run(tmp_path, capsys):
    assert main(["replay", str(tmp_path)]) == 2
    assert "manifest.json" in capsys.readouterr().err and not (tmp_path / "replay.html").exists()


def test_animate_and_html_share_one_recording_of_the_run(tmp_path):
    if importlib.util.find_spec("matplotlib") is None:
        pytest.skip("needs matplotlib")
    from PIL import Image

    from troopers.snapshots import ANIMATION_FRAMES, Recorder

    calls = []
    real = Recorder.__call__
    Recorder.__call__ = lambda self, sim: (calls.append(id(self)), real(self, sim))[1]
    try:
        assert main(RUN + ["--t-max", "20", "--animate", "--html", "--out", str(tmp_path / "r"), "--quiet"]) == 0
    finally:
        Recorder.__call__ = real
    assert len(set(calls)) == 1  # one recorder, called once a step
    steps = json.loads((tmp_path / "r" / "summary.json").read_text())["steps"]
    assert len(calls) == steps and steps > ANIMATION_FRAMES  # t = 0 and every step but the last
    with Image.open(tmp_path / "r" / "animation.gif") as gif:
        assert gif.n_frames <= ANIMATION_FRAMES  # the animation thins the page's frames


def test_a_run_that_may_take_minutes_more_says_so_once(tmp_path, capsys, monkeypatch):
    """After ``LONG_RUN_NOTE_S`` of wall clock, a run whose pace so far needs as long again to
    reach t_max prints one note (here the threshold is 0 s: the first check is due at once)."""
    from troopers import cli

    monkeypatch.setattr(cli, "LONG_RUN_NOTE_S", 0.0)
    assert main(RUN + ["--t-max", "30", "--out", str(tmp_path / "a")]) == 0
    err = capsys.readouterr().err
    assert err.count("note: a long run:") == 1 and "of 30 s simulated" in err and "--t-max" in err
    assert main(RUN + ["--t-max", "30", "--quiet", "--out", str(tmp_path / "b")]) == 0
    assert "long run" not in capsys.readouterr().err


def test_the_long_run_note_projects_the_pace_to_the_limit():
    from types import SimpleNamespace

    from troopers.cli import _long_run_note

    early = SimpleNamespace(t=10.0, explored_fraction=0.4)
    assert "up to 59 min more" in _long_run_note(early, 600.0, 60.0)  # 60 s for 10 s: 590 s left take 59 min
    late = SimpleNamespace(t=500.0, explored_fraction=0.9)
    assert _long_run_note(late, 600.0, 60.0) is None  # 12 s left: nothing to say


def test_the_command_line_and_python_write_the_same_run_folder(tmp_path):
    """``troopers run --out A`` and ``troopers.run_folder.run_to_folder(scenario, B)`` give the same
    files, byte for byte but for the wall clock and the command line recorded."""
    from troopers.run_folder import run_to_folder
    from troopers.scenario import DEFAULT_SCENARIO

    assert main(["run", "--map", "open", "--robots", "2", "--t-max", "8", "--quiet", "--out", str(tmp_path / "cli")]) == 0
    sc = DEFAULT_SCENARIO.with_overrides({"map": "open", "robots": 2, "t_max": 8.0})
    run_to_folder(sc, tmp_path / "py")
    names = sorted(p.name for p in (tmp_path / "cli").iterdir())
    assert names == sorted(p.name for p in (tmp_path / "py").iterdir()) and "map.png" in names
    for name in ("coverage.csv", "trajectories.csv", "events.csv"):
        assert (tmp_path / "cli" / name).read_bytes() == (tmp_path / "py" / name).read_bytes(), name
    drop = lambda d: {k: v for k, v in d.items() if k not in ("wall_clock_s", "command")}  # noqa: E731
    for name in ("summary.json", "manifest.json"):
        cli, py = (json.loads((tmp_path / f / name).read_text()) for f in ("cli", "py"))
        assert drop(cli) == drop(py), name
