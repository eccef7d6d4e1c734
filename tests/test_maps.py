"""Behaviour tests for troopers.maps: ROS/image I/O, built-in scenes and generators."""

from __future__ import annotations

import re
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from PIL import Image
from scipy import ndimage
from scipy.spatial import ConvexHull

from troopers.errors import MapFormatError
from troopers.grid import FREE, OCCUPIED, UNKNOWN, Grid
from troopers.maps import (
    BUILTIN_MAPS,
    DEFAULT_MAP,
    GENERATORS,
    builtin_map,
    builtin_names,
    classify_image,
    generate,
    load_map,
    read_image_map,
    read_ros_map,
    write_ros_map,
)

from .conftest import SHARED_MAPS, shared_maps_missing

FOUR = ndimage.generate_binary_structure(2, 1)


# --------------------------------------------------------------------------- helpers


def save_image(path: Path, pixels: np.ndarray, mode: str | None = None) -> Path:
    """Save ``pixels`` (image orientation: row 0 is the TOP row) with Pillow."""
    img = Image.fromarray(pixels, mode=mode) if mode else Image.fromarray(pixels)
    img.save(path)
    return path


def write_yaml(path: Path, **keys: object) -> Path:
    data = {"image": "map.png", "resolution": 0.05, "origin": [0.0, 0.0, 0.0]}
    data.update(keys)
    data = {k: v for k, v in data.items() if v is not None}
    path.write_text(yaml.safe_dump(data))
    return path


def ros_map(tmp_path: Path, pixels: np.ndarray, pil_mode: str | None = None, **keys: object) -> Grid:
    save_image(tmp_path / "map.png", pixels, pil_mode)
    return read_ros_map(write_yaml(tmp_path / "map.yaml", **keys))


def row(*values: int) -> np.ndarray:
    return np.array([values], dtype=np.uint8)


def eroded_free(grid: Grid, radius_m: float) -> np.ndarray:
    """Free cells whose centre is more than ``radius_m`` from every occupied cell centre."""
    dist = ndimage.distance_transform_edt(np.pad(grid.free, 1))[1:-1, 1:-1]
    return dist * grid.resolution > radius_m


def n_components(mask: np.ndarray) -> int:
    return int(ndimage.label(mask, structure=FOUR)[1])


# --------------------------------------------------------------------------- pixel rule


def test_thresholds_are_strict_at_exact_values() -> None:
    # occupied_thresh 0.6 <=> v = 102 (p = 153/255); free_thresh 0.2 <=> v = 204 (p = 51/255)
    img = Image.fromarray(row(101, 102, 103, 203, 204, 205))
    cls = classify_image(img, occupied_thresh=0.6, free_thresh=0.2)
    assert cls.tolist() == [[OCCUPIED, UNKNOWN, UNKNOWN, UNKNOWN, UNKNOWN, FREE]]


def test_free_threshold_strict_through_ros_reader(tmp_path: Path) -> None:
    grid = ros_map(tmp_path, row(0, 203, 204, 205, 254), occupied_thresh=0.6, free_thresh=0.2)
    # unknown (p == free_thresh) becomes occupied in the ground truth
    assert grid.occupied.tolist() == [[True, True, True, False, False]]


def test_default_thresholds_are_nav2(tmp_path: Path) -> None:
    # free_thresh defaults to 0.25: v = 192 -> p = 63/255 < 0.25 free; v = 191 -> p = 64/255 not
    grid = ros_map(tmp_path, row(191, 192, 254))
    assert grid.occupied.tolist() == [[True, False, False]]
    img = Image.fromarray(row(89, 90))  # occupied_thresh 0.65: p(89) = 166/255 > 0.65, p(90) < 0.65
    assert classify_image(img).tolist() == [[OCCUPIED, UNKNOWN]]


def test_negate(tmp_path: Path) -> None:
    grid = ros_map(tmp_path, row(0, 254, 30), negate=1)
    assert grid.occupied.tolist() == [[False, True, False]]
    cls = classify_image(Image.fromarray(row(0, 254)), negate=True)
    assert cls.tolist() == [[FREE, OCCUPIED]]


def test_row_flip_top_pixel_is_last_row(tmp_path: Path) -> None:
    pixels = np.full((3, 4), 254, np.uint8)
    pixels[0, 2] = 0  # image top row
    grid = ros_map(tmp_path, pixels)
    expected = np.zeros((3, 4), bool)
    expected[2, 2] = True
    assert np.array_equal(grid.occupied, expected)


def test_origin_and_resolution(tmp_path: Path) -> None:
    pixels = np.full((5, 8), 254, np.uint8)
    grid = ros_map(tmp_path, pixels, resolution=0.1, origin=[-1.5, 2.25, 0.0])
    assert grid.shape == (5, 8)
    assert grid.resolution == pytest.approx(0.1)
    assert grid.origin == (-1.5, 2.25)
    assert grid.world_to_cell(-1.45, 2.3) == (0, 0)
    assert grid.name == "map"


def test_image_relative_to_yaml_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    sub = tmp_path / "maps"
    sub.mkdir()
    save_image(sub / "m.png", np.full((2, 2), 254, np.uint8))
    write_yaml(sub / "m.yaml", image="m.png")
    monkeypatch.chdir(tmp_path)
    assert read_ros_map("maps/m.yaml").shape == (2, 2)


def test_colour_and_alpha(tmp_path: Path) -> None:
    rgba = np.array(
        [[[0, 0, 0, 255], [254, 254, 254, 255], [255, 255, 0, 255], [255, 255, 150, 255], [254, 254, 254, 0]]],
        np.uint8,
    )
    # mean of RGB: 0 occupied, 254 free, 170 unknown (p = 1/3), 220 free; alpha ignored (trinary)
    grid = ros_map(tmp_path, rgba, "RGBA")
    assert grid.occupied.tolist() == [[True, False, True, False, False]]
    grid = ros_map(tmp_path, rgba[..., :3].copy(), "RGB")
    assert grid.occupied.tolist() == [[True, False, True, False, False]]
    # scale mode: a transparent pixel is unknown
    grid = ros_map(tmp_path, rgba, "RGBA", mode="scale")
    assert grid.occupied.tolist() == [[True, False, True, False, True]]


def test_sixteen_bit_png(tmp_path: Path) -> None:
    # free_thresh 0.2 <=> v = 52428 of 65535 (p = 13107/65535)
    pixels = np.array([[0, 52427, 52428, 52429, 65535]], np.uint16)
    grid = ros_map(tmp_path, pixels, free_thresh=0.2)
    assert grid.occupied.tolist() == [[True, True, True, False, False]]


def test_pgm(tmp_path: Path) -> None:
    pixels = np.array([[254, 0], [254, 254]], np.uint8)
    Image.fromarray(pixels).save(tmp_path / "m.pgm")
    grid = read_ros_map(write_yaml(tmp_path / "m.yaml", image="m.pgm"))
    assert grid.occupied.tolist() == [[False, False], [False, True]]


def test_raw_mode(tmp_path: Path) -> None:
    grid = ros_map(tmp_path, row(0, 50, 64, 65, 100, 101, 255), mode="raw")
    assert grid.occupied.tolist() == [[False, False, False, True, True, True, True]]
    cls = classify_image(Image.fromarray(row(0, 100, 255)), mode="raw")
    assert cls.tolist() == [[FREE, OCCUPIED, UNKNOWN]]


def test_read_image_map(tmp_path: Path) -> None:
    path = save_image(tmp_path / "plain.png", np.array([[0, 254], [254, 254]], np.uint8))
    grid = read_image_map(path, 0.2, origin=(1.0, -1.0))
    assert grid.occupied.tolist() == [[False, False], [True, False]]
    assert grid.resolution == pytest.approx(0.2) and grid.origin == (1.0, -1.0)
    assert grid.name == "plain"
    # default free_thresh is 0.196: v = 205 (ROS "unknown") -> p = 50/255 > 0.196 -> unknown
    path = save_image(tmp_path / "edge.png", row(205, 206, 254))
    assert read_image_map(path, 0.1).occupied.tolist() == [[True, False, False]]
    path = save_image(tmp_path / "neg.png", row(0, 254))
    assert read_image_map(path, 0.1, negate=True).occupied.tolist() == [[False, True]]


# --------------------------------------------------------------------------- writer


def test_round_trip(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    occ = rng.random((37, 53)) < 0.3
    grid = Grid(occ, resolution=0.07, origin=(-3.25, 1.1), name="x")
    out = write_ros_map(grid, tmp_path / "saved.yaml")
    assert out == tmp_path / "saved.yaml"
    back = read_ros_map(out)
    assert np.array_equal(back.occupied, grid.occupied)
    assert back.resolution == grid.resolution and back.origin == grid.origin
    pixels = np.asarray(Image.open(tmp_path / "saved.png"))
    assert set(np.unique(pixels).tolist()) <= {0, 254}
    assert pixels[0, 0] == (0 if occ[-1, 0] else 254)  # image top row is the grid's last row
    meta = yaml.safe_load((tmp_path / "saved.yaml").read_text())
    assert meta == {
        "image": "saved.png",
        "mode": "trinary",
        "resolution": 0.07,
        "origin": [-3.25, 1.1, 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    }
    assert sorted(p.name for p in tmp_path.iterdir()) == ["saved.png", "saved.yaml"]


def test_write_custom_image_name_pgm(tmp_path: Path) -> None:
    grid = builtin_map("cup")
    write_ros_map(grid, tmp_path / "c.yaml", image_name="cup-image.pgm")
    assert (tmp_path / "cup-image.pgm").is_file()
    assert np.array_equal(read_ros_map(tmp_path / "c.yaml").occupied, grid.occupied)


def test_write_replaces_atomically(tmp_path: Path) -> None:
    a = Grid(np.eye(4, dtype=bool), 0.1)
    b = Grid(np.zeros((4, 4), dtype=bool), 0.1)
    write_ros_map(a, tmp_path / "m.yaml")
    write_ros_map(b, tmp_path / "m.yaml")
    assert np.array_equal(read_ros_map(tmp_path / "m.yaml").occupied, b.occupied)
    assert not [p for p in tmp_path.iterdir() if p.suffix == ".tmp"]


def test_written_maps_have_a_plain_files_mode(tmp_path: Path) -> None:
    import os

    umask = os.umask(0o022)
    try:
        write_ros_map(Grid(np.eye(4, dtype=bool), 0.1), tmp_path / "m.yaml")
    finally:
        os.umask(umask)
    assert {oct(p.stat().st_mode & 0o777) for p in tmp_path.iterdir()} == {oct(0o644)}


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    occ=st.integers(1, 12).flatmap(
        lambda r: st.integers(1, 12).flatmap(
            lambda c: st.lists(st.booleans(), min_size=r * c, max_size=r * c).map(
                lambda v: np.array(v, bool).reshape(r, c)
            )
        )
    ),
    res=st.sampled_from([0.01, 0.05, 0.1, 0.25, 1.0 / 3.0]),
    ox=st.floats(-1e4, 1e4, allow_nan=False),
    oy=st.floats(-1e4, 1e4, allow_nan=False),
)
def test_round_trip_property(occ: np.ndarray, res: float, ox: float, oy: float) -> None:
    occ = occ.copy()
    occ[0, 0] = False  # a map needs a free cell
    grid = Grid(occ, resolution=res, origin=(ox, oy))
    with tempfile.TemporaryDirectory() as d:
        back = read_ros_map(write_ros_map(grid, Path(d) / "g.yaml"))
    assert np.array_equal(back.occupied, grid.occupied)
    assert back.resolution == grid.resolution and back.origin == grid.origin


# --------------------------------------------------------------------------- errors


def _err(func: Callable[..., object], *args: object, **kwargs: object) -> str:
    with pytest.raises(MapFormatError) as info:
        func(*args, **kwargs)
    return str(info.value)


@pytest.mark.parametrize(
    ("keys", "problem"),
    [
        ({"image": None}, "missing required key 'image'"),
        ({"resolution": None}, "missing required key 'resolution'"),
        ({"origin": None}, "missing required key 'origin'"),
        ({"resolution": 0}, "resolution must be > 0"),
        ({"resolution": -0.05}, "resolution must be > 0"),
        ({"resolution": "fine"}, "resolution must be a number"),
        ({"resolution": True}, "resolution must be a number"),
        ({"origin": [0.0, 0.0, 0.5]}, "origin yaw must be 0"),
        ({"origin": "zero"}, "origin must be a list"),
        ({"origin": [0.0]}, "origin must be a list"),
        ({"occupied_thresh": 1.5}, "occupied_thresh must be in [0, 1]"),
        ({"free_thresh": -0.1}, "free_thresh must be in [0, 1]"),
        ({"free_thresh": 0.7}, "free_thresh (0.7) must be less than occupied_thresh"),
        ({"negate": 2}, "negate must be 0 or 1"),
        ({"mode": "binary"}, "unknown mode 'binary'"),
        ({"colour": "red"}, "unknown key(s) colour"),
        ({"image": 5}, "image must be a file name"),
    ],
)
def test_bad_yaml_values(tmp_path: Path, keys: dict, problem: str) -> None:
    save_image(tmp_path / "map.png", np.full((2, 2), 254, np.uint8))
    path = write_yaml(tmp_path / "map.yaml", **keys)
    msg = _err(read_ros_map, path)
    assert problem in msg
    assert "map.yaml" in msg


def test_missing_yaml_file(tmp_path: Path) -> None:
    msg = _err(read_ros_map, tmp_path / "nope.yaml")
    assert "nope.yaml" in msg and "not found" in msg


def test_yaml_syntax_error(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("image: [unclosed\nresolution: 0.05\n")
    msg = _err(read_ros_map, path)
    assert "bad.yaml" in msg and "YAML syntax error" in msg


@pytest.mark.parametrize("text", ["- a\n- b\n", "just a string\n", ""])
def test_yaml_not_a_mapping(tmp_path: Path, text: str) -> None:
    path = tmp_path / "list.yaml"
    path.write_text(text)
    msg = _err(read_ros_map, path)
    assert "list.yaml" in msg and "mapping" in msg


def test_missing_image(tmp_path: Path) -> None:
    msg = _err(read_ros_map, write_yaml(tmp_path / "map.yaml", image="gone.png"))
    assert "gone.png" in msg and "not found" in msg


def test_not_an_image(tmp_path: Path) -> None:
    (tmp_path / "map.png").write_text("this is not a PNG")
    msg = _err(read_ros_map, write_yaml(tmp_path / "map.yaml"))
    assert "map.png" in msg and "not an image" in msg
    msg = _err(read_image_map, tmp_path / "map.png", 0.05)
    assert "not an image" in msg


def test_no_free_cell(tmp_path: Path) -> None:
    msg = _err(ros_map, tmp_path, np.zeros((3, 3), np.uint8))
    assert "map.yaml" in msg and "map has no free cell" in msg
    # all unknown (p = 127/255, between the thresholds) is no better
    msg = _err(ros_map, tmp_path, np.full((3, 3), 128, np.uint8))
    assert "map has no free cell" in msg


def test_read_image_map_bad_parameters(tmp_path: Path) -> None:
    path = save_image(tmp_path / "p.png", np.full((2, 2), 254, np.uint8))
    assert "resolution must be > 0" in _err(read_image_map, path, 0.0)
    assert "free_thresh" in _err(read_image_map, path, 0.1, free_thresh=0.9)
    assert "not found" in _err(read_image_map, tmp_path / "q.png", 0.1)


def test_write_errors(tmp_path: Path) -> None:
    grid = builtin_map("open")
    assert "does not exist" in _err(write_ros_map, grid, tmp_path / "no" / "m.yaml")
    assert ".png or .pgm" in _err(write_ros_map, grid, tmp_path / "m.yaml", image_name="m.jpg")


# --------------------------------------------------------------------------- load_map


def test_load_map_dispatch(tmp_path: Path) -> None:
    grid = builtin_map("office")
    write_ros_map(grid, tmp_path / "office.yaml")
    assert np.array_equal(load_map(tmp_path / "office.yaml").occupied, grid.occupied)
    assert np.array_equal(load_map(str(tmp_path / "office.yaml")).occupied, grid.occupied)
    img = load_map(tmp_path / "office.png", resolution=0.05, origin=(2.0, 3.0))
    assert np.array_equal(img.occupied, grid.occupied) and img.origin == (2.0, 3.0)
    assert load_map("paper-fig3") is builtin_map("paper-fig3")
    assert load_map("gen:rooms:3").name == "rooms-seed3"
    assert np.array_equal(load_map("gen:rooms:3").occupied, generate("rooms", 3).occupied)
    small = load_map("gen:rooms:2:width_m=8:height_m=6")
    assert small.shape == (120, 160)


def test_load_map_errors(tmp_path: Path) -> None:
    save_image(tmp_path / "p.png", np.full((2, 2), 254, np.uint8))
    assert "--resolution is needed for a plain image" in _err(load_map, tmp_path / "p.png")
    msg = _err(load_map, "no-such-scene")
    assert "no-such-scene" in msg
    for name in builtin_names():
        assert name in msg
    assert "not found" in _err(load_map, tmp_path / "absent.yaml")
    assert "unknown map generator 'maze'" in _err(load_map, "gen:maze:1")
    assert "not an integer" in _err(load_map, "gen:rooms:one")
    assert "gen:KIND:SEED" in _err(load_map, "gen:rooms")
    assert "unknown parameter(s) walls" in _err(load_map, "gen:rooms:1:walls=3")


# --------------------------------------------------------------------------- real maps


def _readme_rows() -> list[tuple[str, int, int, float, float, float]]:
    rows = []
    for line in (SHARED_MAPS / "README.md").read_text().splitlines():
        m = re.match(
            r"\|\s*([\w-]+)\s*\|\s*(\d+)x(\d+)\s*\|\s*([\d.]+)\s*\|\s*\(([-\d.]+),\s*([-\d.]+)\)", line
        )
        if m:
            name, w, h, res, x, y = m.groups()
            rows.append((name, int(w), int(h), float(res), float(x), float(y)))
    return rows


def _real_maps() -> list:
    if not (SHARED_MAPS / "README.md").is_file():
        return [pytest.param(None, id="maps-missing")]  # the test skips or fails (shared_maps_missing)
    return [pytest.param(r, id=r[0]) for r in _readme_rows()]


@pytest.mark.parametrize("entry", _real_maps())
def test_real_map(entry: tuple[str, int, int, float, float, float] | None) -> None:
    if entry is None:
        shared_maps_missing(SHARED_MAPS / "README.md")
    name, w, h, res, x, y = entry
    yaml_path = SHARED_MAPS / f"{name}.yaml"
    if not yaml_path.is_file():
        shared_maps_missing(yaml_path)
    grid = load_map(yaml_path)
    assert grid.shape == (h, w)
    assert grid.resolution == pytest.approx(res)
    assert grid.is_free_world(x, y), f"README start ({x}, {y}) of {name} is not free"


def test_real_maps_listed() -> None:
    if not (SHARED_MAPS / "README.md").is_file():
        shared_maps_missing(SHARED_MAPS / "README.md")
    assert len(_readme_rows()) >= 10


# --------------------------------------------------------------------------- built-in scenes

SIZES = {"office": (12.0, 8.0)}


def _concave_obstacles(grid: Grid) -> int:
    """Obstacles (besides the frame) whose area is well below their convex hull's."""
    inner = grid.occupied.copy()
    inner[[0, -1], :] = False
    inner[:, [0, -1]] = False
    lab, n = ndimage.label(inner, structure=np.ones((3, 3), bool))
    count = 0
    for i in range(1, n + 1):
        rr, cc = np.nonzero(lab == i)
        if rr.size < 10:
            continue
        pts = np.concatenate([np.c_[cc + dx, rr + dy] for dx in (0, 1) for dy in (0, 1)])
        if rr.size / ConvexHull(pts).volume < 0.7:
            count += 1
    return count


def test_builtin_names() -> None:
    names = builtin_names()
    for required in ("paper-fig2", "paper-fig3", "paper-fig6", "cup", "rings", "office", "open"):
        assert required in names
    assert DEFAULT_MAP == "paper-fig3" and DEFAULT_MAP in names
    assert list(BUILTIN_MAPS) == names


@pytest.mark.parametrize("name", builtin_names())
def test_builtin_scene(name: str) -> None:
    grid = builtin_map(name)
    assert builtin_map(name) is grid
    assert grid.name == name
    assert grid.resolution == 0.05 and grid.origin == (0.0, 0.0)
    w, h = SIZES.get(name, (10.0, 10.0))
    assert (grid.width_m, grid.height_m) == pytest.approx((w, h))
    assert grid.occupied[[0, -1], :].all() and grid.occupied[:, [0, -1]].all()
    assert n_components(grid.free) == 1
    lo, hi = int(round(0.3 / 0.05)), int(round(1.5 / 0.05))
    assert grid.free[lo:hi, lo:hi].all(), "deployment corner must be free"
    # every passage >= 0.8 m: a robot disc of radius 0.35 m still reaches all of the free space
    eroded = eroded_free(grid, 0.35)
    lab, n = ndimage.label(eroded, structure=FOUR)
    assert n == 1
    assert lab[grid.world_to_cell(1.0, 1.0)] == 1
    with pytest.raises(ValueError):
        grid.occupied[1, 1] = True


@pytest.mark.parametrize(("name", "least"), [("paper-fig2", 5), ("paper-fig3", 3), ("paper-fig6", 2), ("cup", 1)])
def test_builtin_scenes_have_non_convex_obstacles(name: str, least: int) -> None:
    assert _concave_obstacles(builtin_map(name)) >= least


def test_open_is_empty_inside() -> None:
    assert not builtin_map("open").occupied[1:-1, 1:-1].any()


def test_builtin_unknown_name() -> None:
    msg = _err(builtin_map, "nowhere")
    assert "nowhere" in msg and "paper-fig3" in msg and "office" in msg


# --------------------------------------------------------------------------- generators

DEFAULT_SHAPES = {"rooms": (300, 400), "cave": (300, 400), "obstacles": (200, 200)}


@pytest.mark.parametrize("kind", sorted(GENERATORS))
def test_generator_properties(kind: str) -> None:
    grids = [generate(kind, seed) for seed in range(4)]
    for seed, grid in enumerate(grids):
        assert grid.name == f"{kind}-seed{seed}"
        assert grid.shape == DEFAULT_SHAPES[kind]
        assert grid.resolution == 0.05 and grid.origin == (0.0, 0.0)
        assert grid.occupied[[0, -1], :].all() and grid.occupied[:, [0, -1]].all()
        assert n_components(grid.free) == 1
        assert grid.free.mean() >= 0.4
        assert grid.is_free_world(1.0, 1.0)
        assert n_components(eroded_free(grid, 0.35)) == 1
    # same seed -> identical grid; different seeds -> different grids
    assert np.array_equal(generate(kind, 2).occupied, grids[2].occupied)
    assert len({g.occupied.tobytes() for g in grids}) == len(grids)


def test_generator_parameters() -> None:
    g = generate("rooms", 5, width_m=9.0, height_m=7.0, room_size_m=(2.5, 4.0), door_m=0.9)
    assert g.shape == (140, 180)
    g = generate("cave", 5, width_m=10.0, height_m=10.0, resolution=0.1, fill=0.4, smoothing=3)
    assert g.shape == (100, 100) and n_components(g.free) == 1
    g = generate("obstacles", 5, count=0)
    assert g.free.mean() > 0.9


@pytest.mark.parametrize(
    ("kind", "params", "problem"),
    [
        ("maze", {}, "unknown map generator 'maze'"),
        ("rooms", {"walls": 2}, "unknown parameter(s) walls"),
        ("rooms", {"width_m": -1}, "width_m must be > 0"),
        ("rooms", {"door_m": 4.0}, "door_m"),
        ("rooms", {"room_size_m": (5, 2)}, "min <= max"),
        ("cave", {"fill": 0.9}, "fill must be in"),
        ("cave", {"smoothing": 1.5}, "smoothing"),
        ("obstacles", {"count": -1}, "count"),
        ("obstacles", {"size_m": "big"}, "size_m"),
    ],
)
def test_generator_bad_parameters(kind: str, params: dict, problem: str) -> None:
    assert problem in _err(generate, kind, 1, **params)


def test_generator_bad_seed() -> None:
    assert "seed" in _err(generate, "rooms", -3)


def test_the_generator_table_in_the_docs_gives_every_parameter_and_default() -> None:
    import inspect

    from troopers.maps import GENERATORS

    doc = (Path(__file__).resolve().parents[1] / "docs" / "scenarios.md").read_text()
    rows = {line.split("|")[1].strip(" `"): line for line in doc.splitlines() if line.startswith("| `")}
    assert set(rows) == set(GENERATORS)
    for kind, fn in GENERATORS.items():
        for name, p in inspect.signature(fn).parameters.items():
            if name == "seed":
                continue
            default = ",".join(f"{v:g}" for v in p.default) if isinstance(p.default, tuple) else f"{p.default:g}"
            assert f"`{name}` ({default}" in rows[kind], (kind, name, default)
