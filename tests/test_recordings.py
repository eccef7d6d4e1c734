"""Recordings for robotics viewers (issue 15, part 2): MCAP files read back with ``mcap`` and
``mcap_ros2``'s own readers, Rerun files with ``rerun.chunk.RrdReader``."""

from __future__ import annotations

import errno
import gc
import json
import os
import signal
import stat
import subprocess
import sys
import textwrap
from collections import defaultdict
from contextlib import contextmanager
from importlib.util import find_spec

import numpy as np
import pytest

from troopers import Scenario
from troopers.cli import main
from troopers.errors import ScenarioError, TroopersError
from troopers.recordings import MissingExtraError, Rates, chain, ns, open_recorder, record_run
from troopers.scenario import build_simulation
from troopers.snapshots import Recorder

pytestmark = pytest.mark.slow  # the fast tier (pytest -m "not slow") leaves these out: CONTRIBUTING.md

mcap_reader = pytest.importorskip("mcap.reader")
mcap_decoder = pytest.importorskip("mcap_ros2.decoder")

# a small scene with a short radio, so sub-teams split and merge, and a robot lost on the way
SCENE = Scenario(map="paper-fig3", robots=4, t_max=8.0, comm_range=2.0, strategy="nearest", losses=((3, 5.0),))
CHECK_T = 3.0  # a time at which a belief grid is sent (a multiple of the grid period)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """One run recorded to both formats, with the beliefs the run had at CHECK_T and at the end."""
    pytest.importorskip("rerun")
    d = tmp_path_factory.mktemp("rec")
    sim = build_simulation(SCENE)
    beliefs = {}

    def grab(s):
        if abs(s.t - CHECK_T) < 1e-9:
            beliefs["mid"] = {int(k): s.beliefs[k].known.copy() for k in np.unique(s.team_of[s.active])}
            beliefs["mid_frontier"] = sum(len(s.beliefs[k].frontier_flat()) for k in np.unique(s.team_of[s.active]))

    snaps = Recorder(max_frames=20)
    rec = open_recorder(mcap=d / "run.mcap", rerun=d / "run.rrd")
    result = sim.run(seed=SCENE.seed, on_step=chain(rec, grab, snaps))
    rec.finish(result, sim)
    live = np.unique(sim.team_of[sim.active])
    beliefs["end"] = {int(k): sim.beliefs[k].known.copy() for k in live}
    return dict(dir=d, result=result, sim=sim, beliefs=beliefs, snaps=snaps.finish(result))


def read_mcap(path):
    """topic -> list of (log_time, publish_time, decoded message), and the summary."""
    out = defaultdict(list)
    with open(path, "rb") as f:
        reader = mcap_reader.make_reader(f, decoder_factories=[mcap_decoder.DecoderFactory()])
        summary = reader.get_summary()
        header = reader.get_header()
        order = []
        for _schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            out[channel.topic].append((message.log_time, message.publish_time, decoded))
            order.append(message.log_time)
    return out, summary, header, order


def ros_to_troopers(values, h, w):
    a = np.asarray(values, dtype=np.int8).reshape(h, w)
    return np.where(a == 100, np.int8(1), a)


def grids_at(msgs, team, t_ns, shape):
    """Sub-team ``team``'s map as a viewer shows it at ``t_ns``: the last full grid, then every
    partial update after it."""
    events = [(lt, 0, m) for lt, _, m in msgs.get(f"/belief/team_{team}", []) if lt <= t_ns]
    events += [(lt, 1, m) for lt, _, m in msgs.get(f"/belief/team_{team}_updates", []) if lt <= t_ns]
    events.sort(key=lambda e: (e[0], e[1]))
    known = None
    for _, kind, m in events:
        if kind == 0:
            known = ros_to_troopers(m.data, m.info.height, m.info.width) if m.info.width else None
        elif known is not None:
            known[m.y:m.y + m.height, m.x:m.x + m.width] = ros_to_troopers(m.data, m.height, m.width)
    return known


@pytest.fixture(scope="module")
def mcap_data(recorded):
    return read_mcap(recorded["dir"] / "run.mcap")


def test_mcap_is_a_ros2_file_with_the_documented_topics(mcap_data):
    msgs, summary, header, _ = mcap_data
    assert header.profile == "ros2"
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
    types = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
    for topic, kind in {"/map": "nav_msgs/msg/OccupancyGrid", "/belief/team_0": "nav_msgs/msg/OccupancyGrid",
                        "/robots/poses": "geometry_msgs/msg/PoseArray", "/robots/markers": "visualization_msgs/msg/MarkerArray",
                        "/robots/roles": "std_msgs/msg/String", "/robot_0/trajectory": "nav_msgs/msg/Path",
                        "/robots/plans": "visualization_msgs/msg/MarkerArray", "/comm/links": "visualization_msgs/msg/MarkerArray",
                        "/frontier": "sensor_msgs/msg/PointCloud2", "/coverage": "std_msgs/msg/Float64",
                        "/belief/team_0_updates": "map_msgs/msg/OccupancyGridUpdate"}.items():
        assert types.get(topic) == kind, topic
    assert summary.statistics.message_count == sum(len(v) for v in msgs.values())


def test_mcap_times_are_simulated_time(recorded, mcap_data):
    msgs, summary, _, order = mcap_data
    result = recorded["result"]
    end = ns(result.summary["sim_time"])
    assert order == sorted(order)  # written in time order: chunks do not overlap in time
    assert order[0] == 0 and order[-1] == end
    assert summary.statistics.message_start_time == 0 and summary.statistics.message_end_time == end
    for topic, items in msgs.items():
        for lt, pt, m in items:
            assert lt == pt
            if hasattr(m, "header"):
                assert m.header.stamp.sec * 10**9 + m.header.stamp.nanosec == lt, topic
                assert m.header.frame_id == "map"


def test_mcap_counts_and_series_match_the_run(recorded, mcap_data):
    msgs, *_ = mcap_data
    result = recorded["result"]
    steps = result.summary["steps"]
    assert len(msgs["/map"]) == 1 and msgs["/map"][0][0] == 0
    assert len(msgs["/robots/poses"]) == len(msgs["/coverage"]) == steps + 1
    assert np.allclose([m.data for _, _, m in msgs["/coverage"]], result.explored)
    xy = np.array([[(p.position.x, p.position.y) for p in m.poses] for _, _, m in msgs["/robots/poses"]])
    assert np.allclose(xy, result.trajectories)
    yaw = np.array([[2 * np.arctan2(p.orientation.z, p.orientation.w) for p in m.poses] for _, _, m in msgs["/robots/poses"]])
    assert np.allclose(np.cos(yaw), np.cos(result.yaw)) and np.allclose(np.sin(yaw), np.sin(result.yaw))
    # grids and frontier clouds: at t = 0 (the first scan), on whole seconds, and at the end
    grid_times = sorted({lt for topic in msgs if topic.startswith("/belief/") for lt, _, _ in msgs[topic]})
    assert grid_times[0] == 0 and grid_times[-1] == ns(result.summary["sim_time"])
    assert all(t % 10**9 == 0 for t in grid_times[:-1])
    assert len(msgs["/frontier"]) == len(grid_times) <= int(result.summary["sim_time"]) + 2
    assert all(len(msgs[f"/robot_{i}/trajectory"]) == len(msgs["/robot_0/trajectory"]) for i in range(SCENE.robots))
    # roles: one JSON message per change of role, sub-team or activity
    infos = [json.loads(m.data) for _, _, m in msgs["/robots/roles"]]
    keys = [(tuple(r), tuple(t)) for r, t in zip(result.roles.tolist(), result.teams.tolist())]
    assert len(infos) == 1 + sum(a != b for a, b in zip(keys, keys[1:]))
    assert infos[-1]["active"] == [True, True, True, False]  # robot 3 was lost at t = 5 s
    assert all(set(i["roles"]) == {"robot"} for i in infos)  # nearest gives no roles: no robot is a "trooper"


def test_mcap_belief_grids_rebuild_the_run_beliefs(recorded, mcap_data):
    msgs, *_ = mcap_data
    shape = recorded["sim"].grid.shape
    assert msgs["/belief/team_0_updates"], "no partial update was written"
    full = sum(len(msgs[t]) for t in msgs if t.startswith("/belief/") and not t.endswith("_updates"))
    assert full < len(msgs["/frontier"]) * 2  # partial updates carry most of the changes
    for when, t_ns in (("mid", ns(CHECK_T)), ("end", ns(recorded["result"].summary["sim_time"]))):
        for team, known in recorded["beliefs"][when].items():
            rebuilt = grids_at(msgs, team, t_ns, shape)
            assert rebuilt is not None and np.array_equal(rebuilt, known), (when, team)
    truth = msgs["/map"][0][2]
    sim = recorded["sim"]
    assert (truth.info.width, truth.info.height) == (shape[1], shape[0])
    assert np.isclose(truth.info.resolution, sim.grid.resolution)
    assert (truth.info.origin.position.x, truth.info.origin.position.y) == sim.grid.origin
    assert np.array_equal(ros_to_troopers(truth.data, shape[0], shape[1]), sim.truth)


def test_mcap_frontier_links_and_plans_at_the_end(recorded, mcap_data):
    msgs, *_ = mcap_data
    sim = recorded["sim"]
    end = ns(recorded["result"].summary["sim_time"])
    lt, _, cloud = msgs["/frontier"][-1]
    assert lt == end
    pts = np.frombuffer(bytes(cloud.data), dtype=np.float32).reshape(-1, 4)
    live = np.unique(sim.team_of[sim.active])
    want = {(int(k), int(c)) for k in live for c in sim.beliefs[k].frontier_flat()}
    cells = sim.grid.to_cell_coords(pts[:, :2].astype(np.float64))
    got = {(int(k), int(np.floor(y)) * sim.grid.shape[1] + int(np.floor(x))) for (x, y), k in zip(cells, pts[:, 3])}
    assert got == want
    lt, _, links = msgs["/comm/links"][-1]
    assert lt == end and links.markers[0].action == 3  # DELETEALL, then the links
    xy, teams = sim.xy_world, np.where(sim.active, sim.team_of, -1)
    pairs = [(i, j) for i in range(sim.n_robots) for j in range(i + 1, sim.n_robots)
             if teams[i] >= 0 and teams[i] == teams[j] and np.hypot(*(xy[i] - xy[j])) <= sim.config.comm_range]
    n_points = sum(len(m.points) for m in links.markers[1:])
    assert n_points == 2 * len(pairs)
    # planned paths: only robots that follow one, each starting where the robot is
    _, _, plans = msgs["/robots/plans"][-1]
    for m in plans.markers[1:]:
        assert m.type == 4 and np.allclose((m.points[0].x, m.points[0].y), xy[m.id])


def test_rerun_recording_reads_back(recorded):
    from rerun.chunk import RrdReader

    result, sim = recorded["result"], recorded["sim"]
    rows = defaultdict(int)
    times = defaultdict(list)
    tiles = {}
    for chunk in RrdReader(recorded["dir"] / "run.rrd").stream():
        path = chunk.entity_path
        batch = chunk.to_record_batch()
        names = batch.schema.names
        if chunk.is_static:
            rows[path] += chunk.num_rows
            continue
        assert "sim_time" in names and "log_time" not in names
        t = batch.column(names.index("sim_time")).cast("int64").to_numpy()
        rows[path] += chunk.num_rows
        times[path].extend(t.tolist())
        if path.startswith("/world/belief/") and any(n.endswith(":data") for n in names):  # else a Clear
            data_col = next(n for n in names if n.endswith(":data"))
            fmt_col = next(n for n in names if n.endswith(":format"))
            tr_col = next(n for n in names if n.endswith(":translation"))
            for k in range(chunk.num_rows):
                if path not in tiles or t[k] >= tiles[path][0]:
                    data = batch.column(names.index(data_col))[k].values.flatten().to_numpy()
                    fmt = batch.column(names.index(fmt_col))[k].as_py()[0]
                    tr = batch.column(names.index(tr_col))[k].as_py()[0]
                    tiles[path] = (t[k], data, fmt, tr)
    end = ns(result.summary["sim_time"])
    steps = result.summary["steps"]
    for path in ("/world/truth", "/scenario", "/summary"):
        assert rows[path] == 1
    assert rows["/world/robots"] == rows["/coverage"] == steps + 1
    for path in ("/world/robots", "/coverage", "/world/frontier", "/world/links", "/world/trajectories"):
        ts = sorted(times[path])
        assert ts[0] >= 0 and ts[-1] == end, path
    assert sorted(times["/coverage"]) == [ns(t) for t in result.t]
    # the final map of sub-team 0, put together from its tiles
    res, (ox, oy) = sim.grid.resolution, sim.grid.origin
    rebuilt = np.full(sim.grid.shape, -2, dtype=np.int16)
    for path, (_, data, fmt, tr) in tiles.items():
        if path.startswith("/world/belief/team_0/"):
            w, h = fmt["width"], fmt["height"]
            c0, r0 = int(round((tr[0] - ox) / res)), int(round((tr[1] - oy) / res))
            rebuilt[r0:r0 + h, c0:c0 + w] = data.view(np.int8).reshape(h, w)
    want = np.where(recorded["beliefs"]["end"][0] == 1, 100, recorded["beliefs"]["end"][0])
    assert np.array_equal(rebuilt, want)


def test_recorder_runs_beside_other_callbacks(recorded):
    snaps = recorded["snaps"]  # the other callback, chained with the recorder, saw the steps too
    assert len(snaps) > 2  # (finish alone would add only the last step)
    assert snaps.steps[-1] == recorded["result"].summary["steps"]


def test_record_run_is_deterministic_and_thins_by_rate(tmp_path):
    scene = Scenario(map="open", robots=2, t_max=3.0)
    a = record_run(scene, mcap=tmp_path / "a.mcap", rates=Rates(pose_every=5, grid_period=2.0))
    msgs, *_ = read_mcap(tmp_path / "a.mcap")
    steps = a.summary["steps"]
    assert len(msgs["/robots/poses"]) == len(range(0, steps + 1, 5)) + (steps % 5 != 0)
    times = [lt for lt, _, _ in msgs["/frontier"]]
    assert times[0] == 0 and times[-1] == ns(a.summary["sim_time"])
    assert all(t % (2 * 10**9) == 0 for t in times[:-1]) and len(times) <= 3
    record_run(scene, mcap=tmp_path / "b.mcap", rates=Rates(pose_every=5, grid_period=2.0))
    assert (tmp_path / "a.mcap").read_bytes() == (tmp_path / "b.mcap").read_bytes()


SMALL = Scenario(map="open", robots=2, t_max=3.0)


def temporaries(folder):
    """The temporary files a recording left in ``folder`` (and below it)."""
    return sorted(p.name for p in folder.rglob("*.tmp"))


@contextmanager
def file_size_limit(limit):
    """Every file write of this process past ``limit`` bytes fails with EFBIG ("File too large"),
    a real OSError from the operating system, as a full disk gives ENOSPC."""
    resource = pytest.importorskip("resource")
    handler = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # EFBIG instead of the signal
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
        signal.signal(signal.SIGXFSZ, handler)


def full_disk_when_closing(monkeypatch, sink_class):
    """``sink_class.close`` (where the end of a small recording is written) runs with no room for
    the file to grow. Nothing else writes a file meanwhile (no compiling, no printing)."""
    close = sink_class.close

    def close_on_a_full_disk(self, summary):
        with file_size_limit(self.temp.stat().st_size):
            close(self, summary)

    monkeypatch.setattr(sink_class, "close", close_on_a_full_disk)


def test_the_recording_is_a_temporary_file_until_the_run_is_complete(tmp_path):
    pytest.importorskip("rerun")
    target = {"mcap": tmp_path / "run.mcap", "rerun": tmp_path / "run.rrd"}
    seen = []

    def look(sim):
        seen.append((sorted(p.name for p in tmp_path.iterdir()), temporaries(tmp_path)))

    record_run(SMALL, mcap=target["mcap"], rerun=target["rerun"], on_step=look)
    names, temps = seen[3]
    assert "run.mcap" not in names and "run.rrd" not in names  # nothing at the paths while the run goes on
    assert [t.split(".")[1:3] for t in temps] == [["run", "mcap"], ["run", "rrd"]]  # .run.mcap.XXXX.tmp
    assert all(n == names for n, _ in seen)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mcap", "run.rrd"]
    umask = os.umask(0)
    os.umask(umask)
    assert all(stat.S_IMODE(p.stat().st_mode) == 0o666 & ~umask for p in target.values())  # a plain file's mode
    msgs, *_ = read_mcap(target["mcap"])
    assert len(msgs["/robots/poses"]) == SMALL.t_max / SMALL.dt + 1


def test_an_interrupted_recording_keeps_the_earlier_file_and_leaves_no_temporary_file(tmp_path):
    pytest.importorskip("rerun")
    mcap, rrd = tmp_path / "a.mcap", tmp_path / "a.rrd"
    record_run(Scenario(map="open", robots=3, t_max=2.0), mcap=mcap, rerun=rrd)  # an earlier, complete recording
    before = {p: p.read_bytes() for p in (mcap, rrd)}
    during = []

    def stop(sim):
        if sim.steps == 5:
            during.append((temporaries(tmp_path), {p: p.read_bytes() for p in before}))
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        record_run(SMALL, mcap=mcap, rerun=rrd, on_step=stop)
    temps, files = during[0]
    assert len(temps) == 2 and files == before  # it was writing elsewhere
    assert {p: p.read_bytes() for p in before} == before and temporaries(tmp_path) == []
    msgs, *_ = read_mcap(mcap)
    assert len(msgs["/robots/poses"]) == 2.0 / SMALL.dt + 1  # still the earlier run

    # the same with open_recorder beside the caller's own loop: abort() drops the new files
    sim = build_simulation(SMALL)
    rec = open_recorder(mcap=mcap, rerun=rrd)
    with pytest.raises(KeyboardInterrupt):
        sim.run(seed=0, on_step=chain(rec, stop))
    rec.abort()
    assert {p: p.read_bytes() for p in before} == before and temporaries(tmp_path) == []
    with pytest.raises(ValueError, match="aborted"):
        rec.finish(sim.result(), sim)


def test_a_write_error_names_the_file_and_leaves_nothing(tmp_path, monkeypatch):
    from troopers.recordings.mcap_sink import McapSink

    path = tmp_path / "a.mcap"
    path.write_bytes(b"the earlier recording")
    full_disk_when_closing(monkeypatch, McapSink)
    with pytest.raises(ScenarioError) as info:
        record_run(SMALL, mcap=path)
    assert str(info.value) == f"cannot write to {path}: File too large"
    assert path.read_bytes() == b"the earlier recording" and temporaries(tmp_path) == []


def test_a_recording_that_fails_at_the_end_puts_no_file_at_any_path(tmp_path, monkeypatch):
    """Two files: the MCAP one is complete when the Rerun one fails; neither is put at its path."""
    pytest.importorskip("rerun")
    from troopers.recordings._staging import write_error
    from troopers.recordings.rerun_sink import RerunSink

    def fail(self, summary):
        raise write_error(self.path, "No space left on device")

    monkeypatch.setattr(RerunSink, "close", fail)
    with pytest.raises(ScenarioError, match="a.rrd: No space left on device"):
        record_run(SMALL, mcap=tmp_path / "a.mcap", rerun=tmp_path / "a.rrd")
    assert list(tmp_path.iterdir()) == []


def test_a_rerun_write_error_from_the_command_line_is_one_line(tmp_path):
    """Rerun writes its file from its own thread and only logs a failed write: a file-size limit
    in a separate process (whose stderr is a pipe, so that the limit does not touch it) while the
    end of the recording is written, as a full disk would."""
    pytest.importorskip("rerun")
    path = tmp_path / "a.rrd"
    path.write_bytes(b"the earlier recording")
    script = textwrap.dedent("""
        import resource, signal, sys
        from troopers.cli import main
        from troopers.recordings.rerun_sink import RerunSink
        close = RerunSink.close
        def close_on_a_full_disk(self, summary):
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
            resource.setrlimit(resource.RLIMIT_FSIZE, (self.temp.stat().st_size, resource.RLIM_INFINITY))
            close(self, summary)
        RerunSink.close = close_on_a_full_disk
        sys.exit(main(sys.argv[1:]))
    """)
    done = subprocess.run([sys.executable, "-c", script, "run", "--map", "open", "--robots", "2", "--t-max", "2",
                           "--out", str(tmp_path / "run"), "--no-figures", "--quiet", "--rerun", str(path)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 2, done.stderr
    assert done.stderr.splitlines()[-1] == f"error: cannot write to {path}: File too large"
    assert "Traceback" not in done.stderr
    assert path.read_bytes() == b"the earlier recording"
    # the run folder, complete before the recording is finished, is kept; no temporary file is left
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.rrd", "run"] and (tmp_path / "run" / "summary.json").exists()


@pytest.mark.parametrize("where, says", [("folder", "it is a folder"), ("under_a_file", "is not a folder")])
def test_a_path_that_cannot_be_written_is_refused_before_the_run(tmp_path, where, says):
    (tmp_path / "folder").mkdir()
    (tmp_path / "file").write_text("x")
    path = tmp_path / "folder" if where == "folder" else tmp_path / "file" / "sub" / "a.mcap"
    with pytest.raises(ScenarioError, match=says) as info:
        record_run(SMALL, mcap=path, on_step=lambda sim: pytest.fail("simulated"))
    assert str(path) in str(info.value)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "folder"] and not any((tmp_path / "folder").iterdir())


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0, reason="root may write anywhere")
def test_a_folder_that_is_not_writable_is_refused_before_the_run(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    try:
        with pytest.raises(ScenarioError, match="is not a writable folder") as info:
            record_run(SMALL, mcap=locked / "new" / "a.mcap", on_step=lambda sim: pytest.fail("simulated"))
        assert "a.mcap" in str(info.value) and not any(locked.iterdir())
    finally:
        locked.chmod(0o700)


def test_a_recording_into_a_missing_folder_from_the_command_line(tmp_path, capsys):
    out = tmp_path / "run"
    path = out / "recordings" / "x.mcap"  # inside --out, which does not exist yet
    rrd = out / "rerun" / "x.rrd"
    rerun = find_spec("rerun") is not None
    assert main(["run", "--map", "open", "--robots", "2", "--t-max", "2", "--out", str(out), "--no-figures",
                 "--record", str(path)] + (["--rerun", str(rrd)] if rerun else [])) == 0
    assert f"MCAP recording: {path}" in capsys.readouterr().err
    msgs, summary, *_ = read_mcap(path)
    assert summary.statistics.message_end_time == ns(2.0) and (out / "summary.json").exists()
    if rerun:
        from rerun.chunk import RrdReader

        assert any(c.entity_path == "/coverage" for c in RrdReader(rrd).stream())
    assert temporaries(tmp_path) == []


def test_an_interrupted_run_from_the_command_line_keeps_the_earlier_recording(tmp_path, capsys, monkeypatch):
    out, path = tmp_path / "run", tmp_path / "rec" / "x.mcap"
    args = ["run", "--map", "open", "--robots", "2", "--t-max", "2", "--out", str(out), "--no-figures", "--quiet",
            "--record", str(path)]
    assert main(args) == 0
    before = path.read_bytes()
    from troopers.sim import Simulation

    step, calls, during = Simulation.step, [], []

    def interrupted_step(sim):
        calls.append(1)
        if len(calls) == 5:
            during.append((temporaries(tmp_path), path.read_bytes() == before))
            raise KeyboardInterrupt
        return step(sim)

    monkeypatch.setattr(Simulation, "step", interrupted_step)
    assert main(args) == 130
    assert "interrupted; nothing written" in capsys.readouterr().err
    (temps, unchanged), = during
    assert len(temps) == 1 and temps[0].startswith(".x.mcap.") and unchanged  # it was writing elsewhere
    assert path.read_bytes() == before and temporaries(tmp_path) == []


def test_a_late_refusal_from_the_command_line_leaves_no_recording(tmp_path, capsys, monkeypatch):
    """The run folder cannot be written after the run (a full disk): the recording is not finished,
    an earlier one stays, and its temporary file goes with the recorder."""
    out, path = tmp_path / "run", tmp_path / "x.mcap"
    path.write_bytes(b"the earlier recording")
    from troopers.metrics import Result

    def full(self, out_dir):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(Result, "save", full)
    assert main(["run", "--map", "open", "--robots", "2", "--t-max", "2", "--out", str(out), "--quiet",
                 "--record", str(path)]) == 2
    assert "No space left on device" in capsys.readouterr().err
    gc.collect()
    assert path.read_bytes() == b"the earlier recording" and sorted(p.name for p in tmp_path.iterdir()) == ["x.mcap"]


def test_full_grids_every_full_period(tmp_path):
    scene = Scenario(map="open", robots=2, t_max=3.0)
    record_run(scene, mcap=tmp_path / "a.mcap", rates=Rates(full_period=1.0))
    msgs, *_ = read_mcap(tmp_path / "a.mcap")
    assert not msgs["/belief/team_0_updates"]
    assert [lt for lt, _, _ in msgs["/belief/team_0"]] == [lt for lt, _, _ in msgs["/frontier"]]


@pytest.mark.parametrize("extra, module", [("mcap", "mcap.writer"), ("rerun", "rerun")])
def test_a_missing_extra_says_what_to_install(tmp_path, monkeypatch, extra, module):
    monkeypatch.setitem(sys.modules, module, None)
    with pytest.raises(MissingExtraError, match=rf"pip install 'troopers\[{extra}\]'") as info:
        open_recorder(**{extra: tmp_path / "x"})
    assert isinstance(info.value, TroopersError)
    assert not (tmp_path / "x").exists()
