"""Bad input on every command: exit code 2, one message naming the problem, no traceback, and
nothing written."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

import troopers
from troopers import Scenario, run_scenario
from troopers.cli import main

ROS = "image: {image}\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"

FILES = {
    "text.png": "hello, not an image\n",
    "text.yaml": "just a line of text\n",
    "noimage.yaml": "resolution: 0.05\norigin: [0, 0, 0]\n",
    "badres.yaml": ROS.format(image="white.png").replace("0.05", "abc"),
    "black.yaml": ROS.format(image="black.png"),
    "grey.yaml": ROS.format(image="grey.png"),
    "textimage.yaml": ROS.format(image="text.png"),
    "lostimage.yaml": ROS.format(image="nope.png"),
    "unknown.toml": "[team]\nrobot = 3\n",
    "wrongtype.toml": "[team]\nrobots = '3'\n",
    "zero.toml": "[team]\nsensor_range = 0\n",
    "negative.toml": "[team]\nsensor_range = -2\n",
    "nan.toml": "[team]\nsensor_range = nan\n",
    "wall.toml": "[team]\nstart = [0.01, 0.01]\n",
    "noroom.toml": "[map]\nsource = 'black.yaml'\n",
    "startint.toml": "[team]\nstart = 5\n",
    "lostmap.toml": "[map]\nsource = 'gone.yaml'\n",
    "flatstarts.toml": "[team]\nrobots = 2\nstarts = [1.0, 2.0]\n",
    "afile": "x",
}


@pytest.fixture
def bad(tmp_path):
    for name, text in FILES.items():
        (tmp_path / name).write_text(text)
    Image.fromarray(np.zeros((40, 40), np.uint8)).save(tmp_path / "black.png")
    Image.fromarray(np.full((40, 40), 205, np.uint8)).save(tmp_path / "grey.png")
    Image.fromarray(np.full((40, 40), 255, np.uint8)).save(tmp_path / "white.png")
    (tmp_path / "folder.yaml").mkdir()
    (tmp_path / "folder.toml").mkdir()
    (tmp_path / "loop.yaml").symlink_to(tmp_path / "loop2.yaml")
    (tmp_path / "loop2.yaml").symlink_to(tmp_path / "loop.yaml")
    return tmp_path


MAPS = [  # (map argument, what the message says)
    ("nope.yaml", "map file not found"),
    ("folder.yaml", "not a file"),
    ("text.png", "--resolution is needed"),
    ("text.yaml", "expected a YAML mapping"),
    ("noimage.yaml", "missing required key 'image'"),
    ("badres.yaml", "resolution must be a number"),
    ("black.yaml", "no free cell"),
    ("grey.yaml", "no free cell"),
    ("textimage.yaml", "not an image"),
    ("lostimage.yaml", "image file not found"),
]

SCENARIOS = [
    ("unknown.toml", "unknown key team.robot"),
    ("wrongtype.toml", "team.robots = '3'"),
    ("zero.toml", "team.sensor_range = 0"),
    ("negative.toml", "team.sensor_range = -2"),
    ("nan.toml", "team.sensor_range = nan"),
    ("wall.toml", "inside a wall"),
    ("noroom.toml", "no free cell"),
    ("startint.toml", "team.start = 5: must be one point [x, y]"),
    ("lostmap.toml", "lostmap.toml: map.source: gone.yaml: map file not found"),
    ("flatstarts.toml", "team.starts = [1.0, 2.0]: must be a list of [x, y] points"),
    ("nope.toml", "not found"),
    ("folder.toml", "is a folder"),
]

CASES = (
    [(["run", "--map", "{d}/" + m, "--out", "{d}/out"], msg) for m, msg in MAPS]
    + [(["run", "--map", "{d}/black.png", "--resolution", "0.05", "--out", "{d}/out"], "no free cell"),
       (["run", "--map", "{d}/text.png", "--resolution", "0.05", "--out", "{d}/out"], "not an image")]
    + [(["run", "{d}/" + f, "--out", "{d}/out"], msg) for f, msg in SCENARIOS]
    + [(["compare", "{d}/" + f, "--seeds", "1", "--out", "{d}/out"], msg) for f, msg in SCENARIOS]
    + [(["maps", "show", "{d}/" + m, "--out", "{d}/out.png"], msg) for m, msg in MAPS]
    + [(["maps", "convert", "{d}/" + m, "{d}/out.yaml"], msg) for m, msg in MAPS]
    + [
        (["run", "--sensor-range", "nan", "--out", "{d}/out"], "sensor_range = nan"),
        (["run", "--sensor-range", "0", "--out", "{d}/out"], "sensor_range = 0"),
        (["run", "--t-max", "-5", "--out", "{d}/out"], "t_max = -5"),
        (["run", "--start", "nan,1", "--out", "{d}/out"], "finite"),
        (["run", "--start", "100,100", "--out", "{d}/out"], "outside the map"),
        (["run", "--robots", "abc", "--out", "{d}/out"], "Invalid value for '--robots'"),
        (["run", "--no-such-option", "--out", "{d}/out"], "No such option"),
        (["run", "--t-max", "1", "--out", "{d}/afile"], "not a folder"),
        (["run", "--t-max", "1", "--out", "{d}/afile/sub"], "cannot write"),
        (["compare", "--strategies", ",", "--out", "{d}/out"], "at least one strategy"),
        (["compare", "--seeds", "1", "--out", "{d}/afile"], "not a folder"),
        (["maps", "show", "open", "--out", "{d}/afile/x.png"], "cannot write"),
        (["maps", "show", "open", "--out", "{d}/out.jpg"], "must end in .png"),
        (["maps", "show", "{d}/white.png", "--resolution", "nan", "--out", "{d}/out.png"], "resolution"),
        (["maps", "generate", "rooms", "--out", "{d}/out.txt"], "FILE.yaml"),
        (["maps", "generate", "rooms", "--out", "{d}/folder.yaml"], "not a file"),
        (["maps", "generate", "rooms", "--out", "{d}/afile/x.yaml"], "cannot write"),
        (["maps", "generate", "blob", "--out", "{d}/out.yaml"], "unknown map generator 'blob'"),
        (["maps", "convert", "open", "{d}/out.png"], "FILE.yaml"),
        (["animate", "{d}/nope"], "not a folder"),
        (["animate", "{d}/afile"], "afile: not a folder (give the output folder of `troopers run`)"),
        (["run", "--map", "{d}/white.png", "--resolution", "1e-300", "--out", "{d}/out"], "is outside [0.0001, 1000]"),
        (["run", "--map", "{d}/black.yaml", "--resolution", "0.1", "--out", "{d}/out"],
         "a resolution applies to plain images only"),
        (["run", "--map", "{d}/loop.yaml", "--out", "{d}/out"], "a symbolic link that leads nowhere"),
        (["animate", "{d}/folder.toml"], "manifest.json: manifest file not found"),
        (["reproduce", "--seeds", "1", "--out", "{d}/afile"], "not a folder"),
        (["frobnicate"], "No such command"),
    ]
)


@pytest.mark.parametrize("args, message", CASES, ids=lambda v: " ".join(v) if isinstance(v, list) else None)
def test_bad_input_gives_one_clear_message_and_writes_nothing(bad, capsys, args, message):
    before = sorted(p.name for p in bad.rglob("*"))
    assert main([a.format(d=bad) for a in args]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert message in err, err
    assert err.startswith("error:") and err.count("error:") == 1 and "\n" not in err and "Traceback" not in err
    assert sorted(p.name for p in bad.rglob("*")) == before  # nothing written, no temporary file left


def test_no_arguments_prints_the_help(capsys):
    assert main([]) == 0
    assert "Usage: troopers" in capsys.readouterr().out


@pytest.mark.parametrize("args", [["animate", "."], ["run", "--animate"], ["reproduce"], ["maps", "show", "open"]])
def test_commands_that_draw_say_how_to_get_matplotlib(monkeypatch, tmp_path, capsys, args):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "matplotlib" else real(name, *a))
    monkeypatch.chdir(tmp_path)
    assert main(args) == 2
    assert "pip install 'troopers[viz]'" in capsys.readouterr().err and not list(tmp_path.iterdir())


@pytest.mark.parametrize("call, message", [
    (lambda: Scenario(starts=5), "team.starts = 5"),
    (lambda: Scenario(resolution="abc"), "map.resolution = 'abc'"),
    (lambda: Scenario(map=None), "map.source = None"),
    (lambda: troopers.run(map=5), "map.source = 5"),
    (lambda: run_scenario("cup"), "expected a troopers.Scenario, got str"),
    (lambda: Scenario(params=(("k_att",),)), "must be (name, value) pairs"),
    (lambda: Scenario(starts=(("x" * 10_000, 1.0),)), "team.start"),
])
def test_the_python_api_raises_troopers_errors_for_wrong_types(call, message):
    with pytest.raises(troopers.TroopersError) as err:
        call()
    assert message in str(err.value) and len(str(err.value)) < 300  # a huge value is cut, not printed whole


BOMB = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{chr(98 + k)}: &{chr(98 + k)} [{', '.join(['*' + chr(97 + k)] * 9)}]\n" for k in range(8)) + "image: *i\n"


@pytest.mark.parametrize("text, message", [
    (BOMB, "aliases (*name) are not allowed in a map file"),
    (ROS.format(image="white.png") + "resolution: 0.1\n", "duplicate key 'resolution'"),
    ("image: white.png\n" + "#" * 70_000 + "\n", "a ROS map file is a few lines"),
    (ROS.format(image="white.png").replace("white.png", "'" + "w" * 5000 + "'"), "cannot open the image file (File name too long)"),
])
def test_map_yaml_that_would_hang_or_mislead_is_refused(bad, capsys, text, message):
    (bad / "evil.yaml").write_text(text)
    assert main(["maps", "show", str(bad / "evil.yaml"), "--out", str(bad / "out.png")]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err) < 600 and not (bad / "out.png").exists(), err


def test_a_map_image_above_the_cell_limit_is_refused_before_decoding(bad, capsys, monkeypatch):
    Image.new("1", (12000, 12000), 1).save(bad / "huge.png")  # a few hundred KB, 144 million cells
    (bad / "huge.yaml").write_text(ROS.format(image="huge.png"))
    assert main(["maps", "show", str(bad / "huge.yaml"), "--out", str(bad / "out.png")]) == 2
    err = capsys.readouterr().err
    assert "12000 x 12000 = 144000000 cells, more than the limit of 67108864" in err and "TROOPERS_MAX_MAP_CELLS" in err
    monkeypatch.setenv("TROOPERS_MAX_MAP_CELLS", "100")
    assert main(["maps", "show", str(bad / "white.png"), "--resolution", "0.05", "--out", str(bad / "out.png")]) == 2
    assert "40 x 40 = 1600 cells, more than the limit of 100" in capsys.readouterr().err
    monkeypatch.setenv("TROOPERS_MAX_MAP_CELLS", "lots")
    assert main(["maps", "show", str(bad / "white.png"), "--resolution", "0.05", "--out", str(bad / "out.png")]) == 2
    assert "TROOPERS_MAX_MAP_CELLS = 'lots'" in capsys.readouterr().err


@pytest.mark.parametrize("args, message", [
    (["--dt", "1e-12"], "this run would need about"),
    (["--dt", "5"], "farther than it senses (sensor_range = 2.0 m); use dt <= 2 s"),
])
def test_runs_that_cannot_fit_or_cannot_sense_are_refused_up_front(bad, capsys, args, message):
    assert main(["run", *args, "--out", str(bad / "out"), "--quiet"]) == 2
    assert message in capsys.readouterr().err and not (bad / "out").exists()


def test_huge_sensor_ranges_and_stall_windows_allocate_no_more_than_the_map(tmp_path):
    from troopers.sim import memory_estimate

    small, huge = (memory_estimate((200, 200), 3, r, 3000) for r in (40.0, 6000.0))
    assert huge["scan buffers"] <= 3 * (4 * 256 * 256 + 8 * 200 * 200)  # capped at the map, not the disc
    assert small["scan buffers"] < huge["scan buffers"]
    for args in (["--sensor-range", "300"], ["--stall-time", "1e9", "--t-max", "5"]):
        assert main(["run", *args, "--t-max", "5", "--out", str(tmp_path / "out"), "--quiet", "--no-figures"]) == 0


def test_sweeps_and_comparisons_of_too_many_trials_are_refused_before_they_are_built(bad, capsys):
    (bad / "big.toml").write_text('seeds = 1000000\n\n[vary]\n"team.robots" = [1, 2, 3]\n"strategy.name" = ["leader", "nearest"]\n')
    assert main(["sweep", str(bad / "big.toml"), "--out", str(bad / "out")]) == 2
    assert "6000000 trials, more than the limit of 100000 (set TROOPERS_MAX_TRIALS" in capsys.readouterr().err
    assert main(["compare", "--seeds", "1000000000", "--out", str(bad / "out")]) == 2
    assert "compare: 3000000000 trials, more than the limit" in capsys.readouterr().err
    assert not (bad / "out").exists()


@pytest.mark.parametrize("name, text, message", [
    ("summary.json", "[1, 2]", "summary.json: must be a JSON object of summary metrics, got list"),
    ("manifest.json", "[" * 200_000 + "]" * 200_000, "manifest.json: not valid JSON"),
    ("manifest.json", '{"scenario": {"params": [["k_att"]]}}', "must be (name, value) pairs"),
])
def test_animate_on_a_damaged_run_folder_gives_one_message(tmp_path, capsys, name, text, message):
    pytest.importorskip("matplotlib")
    run = tmp_path / "run"
    assert main(["run", "--map", "open", "--robots", "1", "--start", "1,1", "--t-max", "3", "--out", str(run),
                 "--quiet", "--no-figures"]) == 0
    (run / name).write_text(text)
    assert main(["animate", str(run), "--frames", "5", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err) < 600


def test_animate_copes_with_odd_but_readable_manifests(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    import json

    run = tmp_path / "run"
    assert main(["run", "--map", "open", "--robots", "1", "--start", "1,1", "--t-max", "3", "--out", str(run),
                 "--quiet", "--no-figures"]) == 0
    manifest = json.loads((run / "manifest.json").read_text())
    (run / "manifest.json").write_text(json.dumps({**manifest, "versions": ["not", "a", "table"]}))
    assert main(["animate", str(run), "--frames", "5", "--quiet"]) == 0  # the replay still matches
    manifest["scenario"]["sensor_range"] = 1e6
    (run / "manifest.json").write_text(json.dumps(manifest))
    assert main(["animate", str(run), "--frames", "5", "--quiet"]) == 2
    assert "the replay does not reproduce the recorded run" in capsys.readouterr().err


NESTED_TOML = "[" + ".".join(["a"] * 340) + "]\nx = 1\n"  # 3 KB, 340 tables deep


@pytest.mark.parametrize("command", [["run", "{f}"], ["compare", "{f}", "--seeds", "1"], ["sweep", "{f}"],
                                     ["tune", "{f}"]])
def test_deeply_nested_files_are_refused_with_one_line(bad, capsys, command):
    if command[0] == "tune":
        pytest.importorskip("optuna")
    path = bad / "nested.toml"
    path.write_text(NESTED_TOML)
    before = sorted(p.name for p in bad.rglob("*"))
    assert main([a.format(f=path) for a in command] + ["--out", str(bad / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert "nested more than 32 levels deep" in err and "\n" not in err and "Traceback" not in err
    assert sorted(p.name for p in bad.rglob("*")) == before


def test_a_refused_run_leaves_no_empty_folders_behind(tmp_path, capsys):
    out = tmp_path / "new" / "deep" / "run"
    assert main(["run", "--map", "open", "--start", "0,0", "--robots", "1", "--out", str(out), "--quiet"]) == 2
    assert "inside a wall" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_an_absurd_mission_length_gets_a_short_memory_figure(bad, capsys):
    assert main(["run", "--t-max", "1e300", "--out", str(bad / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "this run would need about" in err and "e+" in err and len(err) < 400


def test_a_3d_run_folder_is_replayed_into_its_page_and_animated(tmp_path, capsys):
    run = tmp_path / "d3"
    assert main(["run", "--map", "gen:city:2:nx=40:ny=40:nz=12", "--robots", "2", "--t-max", "2", "--out", str(run),
                 "--quiet", "--no-figures"]) == 0
    before = sorted(p.name for p in run.iterdir())
    assert main(["replay", str(run), "--quiet"]) == 0  # replayed, checked, written
    assert sorted(p.name for p in run.iterdir()) == sorted(before + ["replay.html"])
    assert main(["replay", str(run), "--out", str(run / "page.txt"), "--quiet"]) == 2
    assert "must end in .html" in capsys.readouterr().err
    pytest.importorskip("matplotlib")
    from PIL import Image

    assert main(["animate", str(run), "--frames", "5", "--quiet"]) == 0  # replayed, checked, drawn
    with Image.open(run / "animation.gif") as im:
        assert 3 <= im.n_frames <= 6  # t = 0, frames up to 5 in all, the end
