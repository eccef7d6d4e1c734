"""The 3-D world: voxel scenes, the city generator, voxel files, reachability, deployment and the
incremental frontier of the voxel belief."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from troopers.belief import BeliefMap
from troopers.errors import MapFormatError, ScenarioError, StartPositionError
from troopers.space import VoxelWorld, city, default_start, deploy3d, is_scene_spec, load_scene, load_voxels, reachable_flyable, save_voxels


def box(nz=8, ny=6, nx=10, **kw):
    occ = np.zeros((nz, ny, nx), bool)
    occ[0] = True
    return VoxelWorld(occ, 0.5, "box", **kw)


# --------------------------------------------------------------------------- VoxelWorld


def test_world_geometry_and_band():
    w = box(floor=1.0, ceiling=3.0)
    assert w.shape == (8, 6, 10) and w.size_m == (5.0, 3.0, 4.0) and w.top == 4.0
    assert w.band == (2, 5)  # layers [1.0, 1.5) .. [2.5, 3.0)
    fly = w.flyable
    assert fly[2:6].all() and not fly[:2].any() and not fly[6:].any()
    assert not fly.flags.writeable and w.flyable is fly  # cached
    p = np.array([[1.0, 2.0, 3.0]])
    assert np.allclose(w.to_world(p), p * 0.5) and np.allclose(w.to_cell_coords(w.to_world(p)), p)
    assert w.truth.dtype == np.int8 and w.truth.sum() == 60
    assert box().band == (0, 7)


def test_band_tolerates_rounded_bounds():
    occ = np.zeros((30, 4, 4), bool)
    w = VoxelWorld(occ, 0.1, floor=0.2, ceiling=0.7)  # 0.2 / 0.1 and 0.7 / 0.1 are not exact in floats
    assert w.band == (2, 6)


def test_heights_top_of_the_highest_voxel():
    occ = np.zeros((6, 3, 4), bool)
    occ[0] = True
    occ[1:4, 1, 2] = True
    occ[5, 2, 3] = True  # a floating voxel: its top counts
    h = VoxelWorld(occ, 2.0).heights()
    assert h.shape == (3, 4)
    assert h[1, 2] == 8.0 and h[2, 3] == 12.0 and h[0, 0] == 2.0
    occ[0] = False
    assert VoxelWorld(occ, 2.0).heights()[0, 0] == 0.0


@pytest.mark.parametrize("occ, match", [
    (np.zeros((4, 4), bool), "3-D"),
    (np.zeros((4, 1, 4), bool), "at least 2"),
    (np.zeros((4, 4, 4), np.uint8), "bool"),
    ([[[False]]], "bool"),
])
def test_world_rejects_bad_arrays(occ, match):
    with pytest.raises(MapFormatError, match=match):
        VoxelWorld(occ, 0.5)


@pytest.mark.parametrize("kw, match", [
    (dict(resolution=0.0), "resolution must be > 0"),
    (dict(resolution=float("nan")), "resolution must be finite"),
    (dict(resolution="1"), "resolution must be a number"),
    (dict(floor=-1.0), r"floor = -1.0 m must lie in \[0, 4\)"),
    (dict(floor=2.0, ceiling=2.0), r"ceiling = 2.0 m must lie in \(2, 4\]"),
    (dict(ceiling=5.0), "ceiling"),
    (dict(floor=1.1, ceiling=1.4), "no whole layer"),
])
def test_world_rejects_bad_parameters(kw, match):
    args = dict(resolution=0.5)
    args.update(kw)
    with pytest.raises(ScenarioError, match=match):
        VoxelWorld(np.zeros((8, 3, 3), bool), **args)


# --------------------------------------------------------------------------- city


def test_city_is_deterministic_and_seeded():
    a = city(11, nx=120, ny=100, nz=30)
    b = city(11, nx=120, ny=100, nz=30)
    c = city(12, nx=120, ny=100, nz=30)
    assert a.occupied.shape == (30, 100, 120) and a.name == "city-seed11"
    assert np.array_equal(a.occupied, b.occupied)
    assert not np.array_equal(a.occupied, c.occupied)


def test_city_structure():
    w = city(2)  # the default 400 x 400 x 60 at 0.5 m
    occ = w.occupied
    assert w.shape == (60, 400, 400) and w.resolution == 0.5
    assert (w.floor, w.ceiling, w.band) == (1.0, 20.0, (2, 39))
    assert occ[0].all()  # the ground slab
    assert not occ[1:, :8, :8].any()  # a street crossing at the corner
    h = w.heights()
    assert (h > w.ceiling).any() and ((h > 1.0) & (h < w.ceiling)).any()  # tall and low buildings
    above = np.maximum.accumulate(occ[::-1], axis=0)[::-1]  # something solid at or above
    overhang = (~occ[1:-1] & above[2:]).any(axis=0)  # a free voxel under a solid one
    assert overhang.sum() > 100  # arcades and skywalks
    free_ground = ~occ[1]
    assert 0.2 < free_ground.mean() < 0.8
    assert reachable_flyable(w, np.array([[4, 4, 4]])).sum() > 0.9 * w.flyable.sum()


def test_city_courtyards_and_skywalks_can_be_asked_for():
    plain = city(5, nx=200, ny=200, nz=40, courtyard=0.0, arcade=0.0, skywalk=0.0)
    occ = plain.occupied
    above = np.maximum.accumulate(occ[::-1], axis=0)[::-1]
    assert not (~occ[1:-1] & above[2:]).any()  # no overhang at all
    walks = city(5, nx=200, ny=200, nz=40, courtyard=1.0, arcade=0.0, skywalk=1.0, height_m=(12, 18), tall=0.0)
    o = walks.occupied
    assert (~o[1:-1] & np.maximum.accumulate(o[::-1], axis=0)[::-1][2:]).any()
    assert walks.occupied[1].sum() < plain.occupied[1].sum()  # courtyards empty some ground


def test_city_is_fast_enough_for_large_scenes():
    w = city(1, nx=800, ny=800, nz=60)  # (no time bound here: benchmarks/bench_space_sensing.py times it)
    assert w.shape == (60, 800, 800)


@pytest.mark.parametrize("kw, match", [
    (dict(bogus=1), "unknown city parameter.*bogus.*accepted: .*street_m"),
    (dict(street_m=(8, 4)), "street_m must have min <= max"),
    (dict(street_m=5), "street_m must be a .min, max. pair"),
    (dict(tall=1.5), r"tall = 1.5 is outside the allowed range: a number in \[0, 1\]"),
    (dict(lots=0), "lots"),
    (dict(nx=8), r"nx = 8 .*\[16"),
    (dict(nz=2.5), "nz must be an integer"),
    (dict(resolution=0), "resolution"),
    (dict(ceiling_m=100.0), "ceiling_m"),
    (dict(floor_m=-1.0), "floor_m"),
    (dict(nz=4, resolution=0.25), r"floor_m = 1.0 m leaves no layer to fly in .* \(nz \* resolution = 1 m\)"),
])
def test_city_rejects_bad_parameters(kw, match):
    args = dict(nx=40, ny=40, nz=20)
    args.update(kw)
    with pytest.raises(ScenarioError, match=match):
        city(0, **args)


def test_city_rejects_bad_seed():
    with pytest.raises(ScenarioError, match="seed"):
        city(-1)


# --------------------------------------------------------------------------- specs and files


def test_scene_specs():
    assert is_scene_spec("gen:city:3") and is_scene_spec("gen:city:3:nx=40") and is_scene_spec("a/b.NPZ")
    assert not is_scene_spec("gen:rooms:3") and not is_scene_spec("cup") and not is_scene_spec("map.yaml")
    w = load_scene("gen:city:4:nx=64:ny=48:nz=16:street_m=6,8:tall=0.5")
    assert w.shape == (16, 48, 64)
    assert np.array_equal(w.occupied, city(4, nx=64, ny=48, nz=16, street_m=(6, 8), tall=0.5).occupied)


@pytest.mark.parametrize("spec, error, match", [
    ("gen:city", MapFormatError, "expected gen:city:SEED"),
    ("gen:city:x", MapFormatError, "seed 'x' is not an integer"),
    ("gen:city:1:nx", MapFormatError, "not key=value"),
    ("gen:town:1", MapFormatError, "unknown 3-D generator 'town'; kinds: city"),
    ("gen:city:1:color=3", ScenarioError, "unknown city parameter"),
    ("gen:city:1:nx=3", ScenarioError, "nx"),
    ("scene.vox", MapFormatError, "unknown scene"),
])
def test_bad_scene_specs(spec, error, match):
    with pytest.raises(error, match=match):
        load_scene(spec)


def test_voxel_file_round_trip(tmp_path):
    w = city(3, nx=40, ny=30, nz=12, floor_m=0.5, ceiling_m=5.0)
    path = save_voxels(w, tmp_path / "town.npz")
    v = load_scene(str(path))
    assert np.array_equal(v.occupied, w.occupied)
    assert (v.resolution, v.floor, v.ceiling, v.name) == (0.5, 0.5, 5.0, "city-seed3")
    save_voxels(box(), tmp_path / "box.npz")
    assert load_voxels(tmp_path / "box.npz").ceiling is None
    np.savez(tmp_path / "plain.npz", occupied=np.ones((3, 3, 3), np.uint8), resolution=0.2)
    p = load_voxels(tmp_path / "plain.npz")
    assert p.name == "plain" and p.occupied.all() and p.floor == 0.0
    assert list(tmp_path.glob(".*")) == []  # no temporary file left behind


def _npz(path, **arrays):
    np.savez(path, **arrays)
    return path


@pytest.mark.parametrize("make, match", [
    (lambda p: p, "voxel file not found"),
    (lambda p: (p.write_bytes(b"not a zip"), p)[1], "not a zip file"),
    (lambda p: (p.write_bytes(b""), p)[1], "not a zip file"),
    (lambda p: _npz(p, resolution=0.5), "lacks the key 'occupied'"),
    (lambda p: _npz(p, occupied=np.zeros((3, 3, 3), bool)), "lacks the key 'resolution'"),
    (lambda p: _npz(p, occupied=np.zeros((3, 3), bool), resolution=0.5), "3-D"),
    (lambda p: _npz(p, occupied=np.zeros((3, 3, 3), np.float32), resolution=0.5), "bool or uint8"),
    (lambda p: _npz(p, occupied=np.full((3, 3, 3), 2, np.uint8), resolution=0.5), "only 0 and 1"),
    (lambda p: _npz(p, occupied=np.zeros((3, 3, 3), bool), resolution=np.nan), "resolution must be finite"),
    (lambda p: _npz(p, occupied=np.zeros((3, 3, 3), bool), resolution=[1, 2]), "resolution must be a scalar"),
    (lambda p: _npz(p, occupied=np.zeros((3, 3, 3), bool), resolution=-1.0), "resolution must be > 0"),
    (lambda p: _npz(p, occupied=np.zeros((3, 3, 3), bool), resolution=1.0, ceiling=9.0), "ceiling"),
    (lambda p: _npz(p, occupied=np.zeros((0, 3, 3), bool), resolution=1.0), "at least 2"),
    (lambda p: _npz(p, occupied=np.zeros((3, 3, 3), bool), resolution=1.0, name=3), "name must be a string"),
    (lambda p: _npz(p, occupied=np.zeros((3, 3, 3), bool), resolution=1.0, extra=3), "unknown key.*extra"),
    (lambda p: _npz(p, occupied=np.array([None] * 27).reshape(3, 3, 3), resolution=1.0), "bool or uint8"),
])
def test_bad_voxel_files(tmp_path, make, match):
    path = make(tmp_path / "bad.npz")
    with pytest.raises(MapFormatError, match=match) as err:
        load_voxels(path)
    assert "bad.npz" in str(err.value)


def test_truncated_voxel_file(tmp_path):
    good = save_voxels(box(), tmp_path / "good.npz")
    cut = tmp_path / "cut.npz"
    cut.write_bytes(good.read_bytes()[:-40])
    with pytest.raises(MapFormatError, match="cut.npz"):
        load_voxels(cut)
    with zipfile.ZipFile(tmp_path / "junk.npz", "w") as zf:
        zf.writestr("occupied.npy", b"\x93NUMPY garbage")
        zf.writestr("resolution.npy", b"junk")
    with pytest.raises(MapFormatError, match="occupied is not a readable array"):
        load_voxels(tmp_path / "junk.npz")


# --------------------------------------------------------------------------- reach and deployment


def test_reachable_flyable_is_6_connected():
    occ = np.zeros((5, 5, 9), bool)
    occ[:, :, 4] = True  # a wall splits the scene
    w = VoxelWorld(occ, 1.0)
    r = reachable_flyable(w, np.array([[1, 1, 1]]))
    assert r[:, :, :4].all() and not r[:, :, 4:].any()
    occ[2, 2, 4] = False  # a hole
    r = reachable_flyable(VoxelWorld(occ, 1.0), np.array([[1.5, 1.5, 1.5]]))  # coordinates are floored
    assert r.sum() == 5 * 5 * 8 + 1
    occ[:, :, 5] = True  # a wall two voxels thick, with holes that touch along an edge only
    occ[3, 3, 5] = False
    r = reachable_flyable(VoxelWorld(occ, 1.0), np.array([[1, 1, 1]]))
    assert not r[:, :, 5:].any()
    occ[2, 2, 5] = False  # now the holes share a face
    assert reachable_flyable(VoxelWorld(occ, 1.0), np.array([[1, 1, 1]]))[:, :, 6:].all()
    with pytest.raises(StartPositionError, match="inside a building"):
        reachable_flyable(w, np.array([[4, 1, 1]]))
    with pytest.raises(StartPositionError, match="outside the scene"):
        reachable_flyable(w, np.array([[9, 1, 1]]))


def test_deploy3d_clusters_the_team():
    w = city(6, nx=80, ny=80, nz=24)
    p = deploy3d(w, 10, np.random.default_rng(1))
    q = deploy3d(w, 10, np.random.default_rng(1))
    assert p.shape == (10, 3) and np.array_equal(p, q)
    start = np.array(default_start(w))
    assert (np.linalg.norm(p - start, axis=1) <= 2.0).all()
    v = np.floor(w.to_cell_coords(p)).astype(int)
    assert len({tuple(x) for x in v}) == 10 and w.flyable[v[:, 2], v[:, 1], v[:, 0]].all()
    assert start[2] == 1.75  # one voxel above the band's floor (1 m), at a voxel centre
    near = deploy3d(w, 3, np.random.default_rng(0), near=(10.2, 3.3, 5.1), spread=1.0)
    assert (np.linalg.norm(near - [10.2, 3.3, 5.1], axis=1) <= 1.0).all()


@pytest.mark.parametrize("near, n, match", [
    ((1.0, 1.0, 0.2), 3, "inside a building"),
    ((1.0, 1.0, 0.7), 3, r"outside the flight band \[1, 20\]"),
    ((1.0, 1.0, 25.0), 3, "outside the flight band"),
    ((-1.0, 1.0, 2.0), 3, "outside the scene"),
    ((1.0, 1.0, 2.0), 0, "number of MAVs"),
    ((1.0, 1.0, 2.0), 10_000, "only .* flyable voxels"),
])
def test_deploy3d_errors_name_the_point(near, n, match):
    w = city(6, nx=80, ny=80, nz=60)
    with pytest.raises(StartPositionError, match=match):
        deploy3d(w, n, np.random.default_rng(0), near=near)


def test_a_belief_for_the_world_takes_its_band():
    assert BeliefMap.for_world(box(floor=1.0)).band == (2, 7)


def _pair(lo, hi):
    return st.tuples(st.floats(lo, hi), st.floats(lo, hi)).map(sorted).map(tuple)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32), st.integers(16, 70), st.integers(16, 70), st.integers(4, 30),
       st.sampled_from([0.25, 0.5, 1.0, 2.0]),
       st.fixed_dictionaries({}, optional={
           "street_m": _pair(0.3, 20), "block_m": _pair(0.3, 60), "height_m": _pair(0.3, 40),
           "tall": st.floats(0, 1), "tall_m": _pair(0.3, 80), "lots": st.integers(1, 8),
           "courtyard": st.floats(0, 1), "arcade": st.floats(0, 1), "arcade_m": _pair(0.3, 10),
           "skywalk": st.floats(0, 1)}))
def test_any_valid_city_parameters_give_a_valid_scene(seed, nx, ny, nz, resolution, params):
    assume(nz * resolution >= 3.0)  # room above the default floor (1 m)
    w = city(seed, nx=nx, ny=ny, nz=nz, resolution=resolution, **params)
    assert w.shape == (nz, ny, nx) and w.occupied[0].all()
    assert np.array_equal(w.occupied, city(seed, nx=nx, ny=ny, nz=nz, resolution=resolution, **params).occupied)
    assert 0 <= w.band[0] <= w.band[1] < nz
    k = min(w.band[0] + 1, w.band[1])
    if w.flyable[k].any():
        p = deploy3d(w, 1, np.random.default_rng(0))
        v = np.floor(w.to_cell_coords(p)).astype(int)[0]
        assert w.flyable[v[2], v[1], v[0]]


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.integers(2, 7), st.integers(2, 7), st.integers(2, 7),
       st.sampled_from([0.1, 0.25, 1.0, 3.0]), st.booleans())
def test_voxel_files_round_trip(tmp_path_factory, seed, nz, ny, nx, resolution, banded):
    rng = np.random.default_rng(seed)
    occ = rng.random((nz, ny, nx)) < 0.4
    top = nz * resolution
    kw = dict(floor=resolution * int(rng.integers(0, nz)), ceiling=top) if banded else {}
    w = VoxelWorld(occ, resolution, f"scene {seed}", **kw)
    path = save_voxels(w, tmp_path_factory.mktemp("vox") / "w.npz")
    v = load_voxels(path)
    assert np.array_equal(v.occupied, occ) and (v.resolution, v.floor, v.ceiling, v.name, v.band) == (
        w.resolution, w.floor, w.ceiling, w.name, w.band)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 10_000), st.integers(0, 255)), min_size=1, max_size=6),
       st.integers(0, 400))
def test_damaged_voxel_files_give_a_map_format_error(tmp_path_factory, edits, cut_bytes):
    """A file with bytes changed or cut off loads as a scene or raises MapFormatError, nothing else."""
    folder = tmp_path_factory.mktemp("bad")
    good = save_voxels(city(1, nx=16, ny=16, nz=6), folder / "good.npz").read_bytes()
    data = bytearray(good[: max(0, len(good) - cut_bytes)])
    for pos, value in edits:
        if data:
            data[pos % len(data)] = value
    (folder / "bad.npz").write_bytes(bytes(data))
    try:
        load_voxels(folder / "bad.npz")
    except MapFormatError as exc:
        assert "bad.npz" in str(exc)
