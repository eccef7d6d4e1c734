"""MCAP recordings of 3-D runs, read back with ``mcap`` and ``mcap_ros2``'s own readers: the poses
and attitudes are the run's, the clouds hold exactly the known occupied voxels and only grow."""

from __future__ import annotations

from collections import defaultdict

import numpy as np
import pytest

mcap_reader = pytest.importorskip("mcap.reader")
mcap_decoder = pytest.importorskip("mcap_ros2.decoder")

from troopers.errors import ScenarioError  # noqa: E402
from troopers.params import SimConfig  # noqa: E402
from troopers.recordings.recorder import ns  # noqa: E402
from troopers.recordings.space_mcap import SPACE_TOPICS, SpaceMcapRecorder, attitude_quaternion, surface_voxels  # noqa: E402
from troopers.space import VoxelWorld  # noqa: E402
from troopers.space.sim import SpaceSimulation  # noqa: E402

from .test_recordings import full_disk_when_closing, temporaries  # noqa: E402


def scene() -> VoxelWorld:
    occ = np.zeros((8, 16, 16), bool)
    occ[0] = True
    occ[:6, 5:10, 6:9] = True  # a tower the MAVs fly around
    return VoxelWorld(occ, 0.5, "tower", floor=0.5)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    path = tmp_path_factory.mktemp("space_mcap") / "run.mcap"
    sim = SpaceSimulation(scene(), 3, "leader", SimConfig(sensor_range=3.0, t_max=8.0))
    rec = SpaceMcapRecorder(path, cloud_period=1.0, full_period=3.0)
    result = sim.run(seed=0, on_step=rec)
    rec.finish(result)
    msgs = defaultdict(list)
    with open(path, "rb") as f:
        reader = mcap_reader.make_reader(f, decoder_factories=[mcap_decoder.DecoderFactory()])
        header, summary = reader.get_header(), reader.get_summary()
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            msgs[channel.topic].append((message.log_time, schema.name, decoded))
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    return dict(result=result, msgs=msgs, header=header, summary=summary, metadata=metadata, rec=rec)


def cloud_points(msg) -> np.ndarray:
    assert [f.name for f in msg.fields] == ["x", "y", "z", "team"]
    return np.frombuffer(bytes(msg.data), dtype=np.float32).reshape(-1, 4)


def voxel_set(points: np.ndarray, resolution: float) -> set[tuple[int, int, int]]:
    ijk = np.floor(points[:, :3] / resolution).astype(int)
    return set(map(tuple, ijk[:, ::-1].tolist()))  # (z, y, x)


def test_a_ros2_file_with_the_documented_topics(recorded):
    msgs = recorded["msgs"]
    assert recorded["header"].profile == "ros2"
    expected = {"/scene/surface", "/belief/occupied", "/belief/occupied_new", "/mavs/roles", "/coverage"}
    expected |= {f"/mav_{i}/pose" for i in range(3)}
    assert set(msgs) == expected
    types = {t.replace("{i}", "0"): kind for t, (kind, _) in SPACE_TOPICS.items()}
    for topic, rows in msgs.items():
        key = "/mav_0/pose" if topic.startswith("/mav_") else topic
        assert {name for _, name, _ in rows} == {types[key]}
    assert "run" in recorded["metadata"]["troopers"] and "summary" in recorded["metadata"]


def test_poses_and_attitudes_are_the_runs(recorded):
    result, msgs = recorded["result"], recorded["msgs"]
    for i in range(3):
        rows = msgs[f"/mav_{i}/pose"]
        assert [lt for lt, _, _ in rows] == [ns(t) for t in result.t]
        xyz = np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z] for _, _, m in rows])
        assert np.allclose(xyz, result.trajectories[:, i])
        q = np.array([[m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w]
                      for _, _, m in rows])
        assert np.allclose(np.linalg.norm(q, axis=1), 1.0)
        yaw, pitch = result.yaw[:, i], result.pitch[:, i]
        axis = np.column_stack([np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), np.sin(pitch)])
        assert np.allclose(rotate_x(q), axis, atol=1e-9)
        assert all(m.header.frame_id == "map" and m.header.stamp.sec * 10**9 + m.header.stamp.nanosec == lt
                   for lt, _, m in rows)
    cov = [m.data for _, _, m in msgs["/coverage"]]
    assert np.allclose(cov, result.explored)


def rotate_x(q: np.ndarray) -> np.ndarray:
    """The unit vector x turned by each quaternion ``(x, y, z, w)``."""
    x, y, z, w = q.T
    return np.column_stack([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)])


def test_attitude_quaternion_nose_up_for_a_positive_pitch():
    q = attitude_quaternion(np.array([0.3, -2.0]), np.array([0.4, -0.7]))
    assert np.allclose(rotate_x(q), [[np.cos(0.4) * np.cos(0.3), np.cos(0.4) * np.sin(0.3), np.sin(0.4)],
                                     [np.cos(-0.7) * np.cos(-2.0), np.cos(-0.7) * np.sin(-2.0), np.sin(-0.7)]])


def test_clouds_hold_the_known_occupied_voxels_and_grow(recorded):
    result, msgs = recorded["result"], recorded["msgs"]
    res = result.grid.resolution
    full, new = msgs["/belief/occupied"], msgs["/belief/occupied_new"]
    assert len(new) >= int(result.t[-1] // 1.0) and len(full) >= int(result.t[-1] // 3.0)  # and one at the end
    sets = [voxel_set(cloud_points(m), res) for _, _, m in full]
    for a, b in zip(sets, sets[1:]):
        assert a <= b  # knowledge only grows
    final = set(map(tuple, np.argwhere(result.belief == 1).tolist()))
    assert sets[-1] == final and full[-1][0] == ns(result.t[-1]) and new[-1][0] == ns(result.t[-1])
    assert all(result.grid.occupied[v] for v in final)
    # the new clouds are disjoint, and up to each full cloud they add up to it
    pieces = [(lt, voxel_set(cloud_points(m), res), len(cloud_points(m))) for lt, _, m in new]
    assert all(len(v) == n for _, v, n in pieces)
    full_at = {m[0]: f for m, f in zip(full, sets)}
    seen: set = set()
    checked = 0
    for lt, v, _ in pieces:
        assert not (seen & v)
        seen |= v
        if lt in full_at:
            assert seen == full_at[lt]
            checked += 1
    assert checked == len(full)  # every full cloud has a new one at its stamp


def test_the_scene_surface_once_at_the_start(recorded):
    result, msgs = recorded["result"], recorded["msgs"]
    (lt, _, msg), = msgs["/scene/surface"]
    assert lt == 0
    pts = cloud_points(msg)
    assert (pts[:, 3] == -1).all()
    surface = surface_voxels(result.grid.occupied)
    assert voxel_set(pts, result.grid.resolution) == set(map(tuple, np.argwhere(surface).tolist()))
    assert surface.sum() < result.grid.occupied.sum()  # the tower's inside is left out


def test_roles_on_change_only(recorded):
    import json

    rows = recorded["msgs"]["/mavs/roles"]
    infos = [json.loads(m.data) for _, _, m in rows]
    assert all(a != b for a, b in zip(infos, infos[1:]))
    assert infos[-1]["roles"] == ["leader" if r == 1 else "trooper" for r in recorded["result"].roles[-1]]


def test_bad_settings(tmp_path):
    with pytest.raises(ValueError, match="pose_every"):
        SpaceMcapRecorder(tmp_path / "a.mcap", pose_every=0)
    with pytest.raises(ValueError, match="cloud_period"):
        SpaceMcapRecorder(tmp_path / "b.mcap", cloud_period=0.0)
    with pytest.raises(ValueError, match="full_period"):
        SpaceMcapRecorder(tmp_path / "c.mcap", full_period=float("inf"))


def read_back(path):
    with open(path, "rb") as f:
        reader = mcap_reader.make_reader(f)
        return reader.get_summary().statistics


def test_an_interrupted_3d_recording_keeps_the_earlier_file_and_leaves_no_temporary_file(tmp_path):
    path = tmp_path / "run.mcap"
    sim = SpaceSimulation(scene(), 2, "nearest", SimConfig(sensor_range=3.0, t_max=2.0))
    rec = SpaceMcapRecorder(path)
    rec.finish(sim.run(seed=1, on_step=rec))  # an earlier, complete recording
    before = path.read_bytes()
    rec = SpaceMcapRecorder(path)
    during = []

    def stop(s):
        rec(s)
        if s.steps == 3:
            during.append((temporaries(tmp_path), path.read_bytes() == before, rec.temp.exists()))
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        sim.run(seed=2, on_step=stop)
    rec.abort()
    (temps, unchanged, exists), = during
    assert temps == [rec.temp.name] and temps[0].startswith(".run.mcap.") and unchanged and exists
    assert path.read_bytes() == before and temporaries(tmp_path) == []
    assert read_back(path).message_end_time == ns(2.0)
    with pytest.raises(ValueError, match="aborted"):
        rec.finish(sim.result())


def test_a_3d_write_error_names_the_file_and_leaves_nothing(tmp_path, monkeypatch):
    from troopers.recordings.mcap_sink import McapSink

    path = tmp_path / "deep" / "er" / "run.mcap"  # folders made for the recording go with it
    full_disk_when_closing(monkeypatch, McapSink)
    sim = SpaceSimulation(scene(), 2, "nearest", SimConfig(sensor_range=3.0, t_max=2.0))
    rec = SpaceMcapRecorder(path)
    assert rec.temp.parent == path.parent and path.parent.is_dir()
    result = sim.run(seed=1, on_step=rec)
    with pytest.raises(ScenarioError) as info:
        rec.finish(result)
    assert str(info.value) == f"cannot write to {path}: File too large"
    assert list(tmp_path.iterdir()) == []


def test_a_3d_run_records_into_a_missing_folder_and_an_interrupted_one_keeps_it(tmp_path, capsys, monkeypatch):
    from troopers.cli import main

    out = tmp_path / "run"
    path = out / "rec" / "city.mcap"  # inside --out, which does not exist yet
    args = ["run", "--map", "gen:city:2:nx=24:ny=24:nz=8", "--robots", "2", "--t-max", "2", "--out", str(out),
            "--no-figures", "--quiet", "--record", str(path)]
    assert main(args) == 0
    assert read_back(path).message_end_time == ns(2.0) and temporaries(tmp_path) == []
    before = path.read_bytes()
    step, calls = SpaceSimulation.step, []

    def interrupted_step(sim):
        calls.append(temporaries(tmp_path))
        if len(calls) == 4:
            raise KeyboardInterrupt
        return step(sim)

    monkeypatch.setattr(SpaceSimulation, "step", interrupted_step)
    assert main(args) == 130
    assert "interrupted; nothing written" in capsys.readouterr().err
    assert len(calls[-1]) == 1 and calls[-1][0].startswith(".city.mcap.")  # what the run was writing
    assert path.read_bytes() == before and temporaries(tmp_path) == []


def test_a_3d_recording_path_that_is_a_folder_is_refused(tmp_path):
    with pytest.raises(ScenarioError, match="it is a folder"):
        SpaceMcapRecorder(tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_a_3d_rerun_recording_holds_the_same_poses_clouds_and_coverage(tmp_path, recorded):
    """The Rerun file of the same run as the MCAP one: the MAVs at every step, the scene's surface
    once, the same clouds at the same times, the coverage series."""
    pytest.importorskip("rerun")
    from rerun.chunk import RrdReader

    from troopers.recordings.space_mcap import SpaceRerunRecorder

    path = tmp_path / "run.rrd"
    sim = SpaceSimulation(scene(), 3, "leader", SimConfig(sensor_range=3.0, t_max=8.0))
    rec = SpaceRerunRecorder(path, cloud_period=1.0, full_period=3.0)
    result = sim.run(seed=0, on_step=rec)
    rec.finish(result)
    assert np.array_equal(result.trajectories, recorded["result"].trajectories)
    times, static, positions = defaultdict(list), set(), {}
    for chunk in RrdReader(path).stream():
        batch = chunk.to_record_batch()
        names = batch.schema.names
        if chunk.is_static:
            static.add(chunk.entity_path)
            continue
        t = batch.column(names.index("sim_time")).cast("int64").to_numpy()
        times[chunk.entity_path].extend(t.tolist())
        if chunk.entity_path == "/world/mavs":
            col = next(n for n in names if n.endswith(":positions"))
            for k in range(chunk.num_rows):
                positions[int(t[k])] = np.array(batch.column(names.index(col))[k].as_py())
    assert {"/world/scene", "/run", "/summary"} <= static
    msgs = recorded["msgs"]
    for entity, topic in (("/world/belief/new", "/belief/occupied_new"), ("/world/belief/occupied", "/belief/occupied"),
                          ("/coverage", "/coverage"), ("/roles", "/mavs/roles")):
        assert sorted(times[entity]) == sorted(m[0] for m in msgs[topic]), entity
    assert sorted(positions) == [ns(v) for v in result.t]
    for k, tk in enumerate(result.t):
        np.testing.assert_allclose(positions[ns(tk)], result.trajectories[k], atol=1e-5)
    assert len(times["/world/mavs/heading"]) == len(result.t)
