"""Reading and writing occupancy maps: ROS ``map_server`` YAML, plain images, named specs.

Pixel rule (nav2 ``map_io`` semantics)
-------------------------------------
A pixel's grey value ``v`` is the mean of its colour channels (alpha is ignored, except in
``scale`` mode where a pixel that is not fully opaque is unknown). With ``vmax`` the largest value
of the image's bit depth (255 or 65535), its occupancy probability is::

    p = (vmax - v) / vmax   if negate == 0
    p = v / vmax            if negate == 1

* ``trinary`` and ``scale``: occupied when ``p > occupied_thresh``, free when
  ``p < free_thresh`` (both strict), otherwise unknown.
* ``raw``: the byte value ``v`` (0..255; 16-bit images are scaled to that range) is itself an
  occupancy percentage: values above 100 (255 is ROS's -1) are unknown, values
  ``>= 100 * occupied_thresh`` are occupied, the rest (0 included) are free. ``negate`` does not
  apply.

The ground-truth :class:`~troopers.grid.Grid` has no unknown state: **unknown cells become
occupied**, because a robot can neither enter nor see through space the map does not describe.
Image rows are flipped so that the image's bottom row becomes grid row 0.

Every problem with a file raises :class:`~troopers.errors.MapFormatError` naming the file and
what is wrong with it.
"""

from __future__ import annotations

import io as _io
import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from PIL import Image, UnidentifiedImageError

from .._files import atomic_write_bytes, atomic_write_text
from .._limits import env_limit
from ..errors import MapFormatError, cut, cut_text
from ..grid import FREE, OCCUPIED, UNKNOWN, Grid
from .builtin import BUILTIN_MAPS, builtin_map, builtin_names
from .generate import GENERATORS, generate

__all__ = [
    "IMAGE_SUFFIXES",
    "ROS_KEYS",
    "YAML_SUFFIXES",
    "classify_image",
    "load_map",
    "read_image_map",
    "read_ros_map",
    "write_ros_map",
]

ROS_KEYS = frozenset({"image", "resolution", "origin", "mode", "negate", "occupied_thresh", "free_thresh"})
"""The keys a ROS ``map_server`` YAML may contain; any other key is an error."""

YAML_SUFFIXES = frozenset({".yaml", ".yml"})
IMAGE_SUFFIXES = frozenset(
    {".png", ".pgm", ".ppm", ".pbm", ".pnm", ".jpg", ".jpeg", ".bmp", ".gif", ".tif", ".tiff", ".webp"}
)

_MODES = ("trinary", "scale", "raw")
_WRITE_FREE = 254
_WRITE_OCCUPIED = 0
_WRITE_FREE_THRESH = 0.196
_WRITE_OCCUPIED_THRESH = 0.65


# --------------------------------------------------------------------------- pixel rule


def _pixels(img: Image.Image, where: str) -> tuple[np.ndarray, np.ndarray | None, int]:
    """Grey-level sum over colour channels, alpha (or None), and the per-channel maximum.

    The returned ``grey`` is an int64 array holding the *sum* of the colour channels; divide by
    ``channels * vmax`` for a shade in [0, 1]. ``channels`` is folded into the returned maximum.
    """
    mode = img.mode
    if mode == "1":
        img, mode = img.convert("L"), "L"
    elif mode in ("P", "PA"):
        has_alpha = mode == "PA" or "transparency" in img.info
        img = img.convert("RGBA" if has_alpha else "RGB")
        mode = img.mode
    elif mode in ("CMYK", "YCbCr", "LAB", "HSV", "RGBX", "RGBa", "La"):
        img = img.convert("RGBA" if mode in ("RGBa", "La") else "RGB")
        mode = img.mode
    arr = np.asarray(img)
    if mode == "L":
        return arr.astype(np.int64), None, 255
    if mode == "LA":
        return arr[..., 0].astype(np.int64), arr[..., 1].astype(np.int64), 255
    if mode in ("RGB", "RGBA"):
        grey = arr[..., :3].astype(np.int64).sum(axis=-1)
        alpha = arr[..., 3].astype(np.int64) if mode == "RGBA" else None
        return grey, alpha, 3 * 255
    if mode.startswith("I;16") or mode == "I":
        vals = arr.astype(np.int64)
        if vals.size and (vals.min() < 0 or vals.max() > 65535):
            raise MapFormatError(f"{where}: pixel values outside 0..65535 are not supported")
        return vals, None, 65535
    raise MapFormatError(f"{where}: unsupported pixel format {cut(mode)}")


def classify_image(
    img: Image.Image,
    *,
    mode: str = "trinary",
    negate: bool = False,
    occupied_thresh: float = 0.65,
    free_thresh: float = 0.25,
    where: str = "image",
) -> np.ndarray:
    """Classify every pixel as free, occupied or unknown (nav2 rule, see the module docstring).

    Parameters
    ----------
    img
        A Pillow image of any grey, colour, palette or 16-bit mode.
    mode
        ``"trinary"``, ``"scale"`` or ``"raw"``.
    negate
        Invert the grey-to-probability mapping (``trinary`` / ``scale`` only).
    occupied_thresh, free_thresh
        Probability thresholds; the comparisons are strict.
    where
        A name for error messages.

    Returns
    -------
    numpy.ndarray
        ``int8`` array in *grid* orientation (row 0 = the image's bottom row) holding
        :data:`~troopers.grid.FREE`, :data:`~troopers.grid.OCCUPIED` or
        :data:`~troopers.grid.UNKNOWN`.

    Raises
    ------
    MapFormatError
        For an unknown mode or an unsupported pixel format.
    """
    if mode not in _MODES:
        raise MapFormatError(f"{where}: unknown mode {cut(mode)}; expected one of {', '.join(_MODES)}")
    grey, alpha, vmax = _pixels(img, where)
    out = np.full(grey.shape, UNKNOWN, dtype=np.int8)
    if mode == "raw":
        v = np.rint(grey * 255.0 / vmax).astype(np.int64)
        known = v <= 100
        occ = known & (v >= 100.0 * occupied_thresh)
        out[known] = FREE
        out[occ] = OCCUPIED
    else:
        p = (grey if negate else vmax - grey) / vmax
        out[p > occupied_thresh] = OCCUPIED
        out[p < free_thresh] = FREE
        if mode == "scale" and alpha is not None:
            out[alpha < 255] = UNKNOWN
    return np.ascontiguousarray(out[::-1])


def _check_file(path: Path, what: str) -> None:
    """Raise :class:`MapFormatError` unless ``path`` is a readable file (names too long, symlink
    loops and the like included)."""
    name = cut_text(str(path), 200)
    try:
        if not path.exists():
            if path.is_symlink():
                raise MapFormatError(f"{name}: a symbolic link that leads nowhere (a loop, or a missing target)")
            raise MapFormatError(f"{name}: {what} file not found")
        if not path.is_file():
            raise MapFormatError(f"{name}: {what} path is not a file")
    except OSError as exc:
        raise MapFormatError(f"{name}: cannot open the {what} file ({exc.strerror or type(exc).__name__})") from None


#: The most cells a map may have (8192 x 8192), checked from the image header before it is
#: decoded; the environment variable ``TROOPERS_MAX_MAP_CELLS`` raises (or lowers) it.
MAX_MAP_CELLS = 8192 * 8192


def max_map_cells() -> int:
    """:data:`MAX_MAP_CELLS`, or the value of ``TROOPERS_MAX_MAP_CELLS``."""
    return env_limit("TROOPERS_MAX_MAP_CELLS", MAX_MAP_CELLS)


def _open_image(path: Path) -> Image.Image:
    _check_file(path, "image")
    limit = max_map_cells()
    previous = Image.MAX_IMAGE_PIXELS
    Image.MAX_IMAGE_PIXELS = None  # our own limit, checked below from the header, replaces Pillow's
    try:
        with Image.open(path) as img:
            w, h = img.size
            if w * h > limit:
                raise MapFormatError(f"{cut_text(str(path), 200)}: {w} x {h} = {w * h} cells, more than the "
                                     f"limit of {limit} (set TROOPERS_MAX_MAP_CELLS to allow more)")
            img.load()
            return img.copy()
    except (UnidentifiedImageError, OSError, ValueError, SyntaxError, Image.DecompressionBombError) as exc:
        raise MapFormatError(f"{cut_text(str(path), 200)}: not an image Pillow can read ({cut_text(str(exc), 200)})") from None
    finally:
        Image.MAX_IMAGE_PIXELS = previous


def _to_grid(classes: np.ndarray, resolution: float, origin: tuple[float, float], name: str, where: str) -> Grid:
    occupied = classes != FREE
    if occupied.all():
        raise MapFormatError(f"{where}: map has no free cell")
    return Grid(occupied, resolution=resolution, origin=origin, name=name)


# --------------------------------------------------------------------------- value checks


def _number(where: str, key: str, value: Any) -> float:
    if isinstance(value, bool):
        raise MapFormatError(f"{where}: {key} must be a number, got {cut(value)}")
    if isinstance(value, str):
        try:
            value = float(value)
        except ValueError:
            raise MapFormatError(f"{where}: {key} must be a number, got {cut(value)}") from None
    if not isinstance(value, (int, float)):
        raise MapFormatError(f"{where}: {key} must be a number, got {cut(value)}")
    v = float(value)
    if not math.isfinite(v):
        raise MapFormatError(f"{where}: {key} must be finite, got {cut(value)}")
    return v


#: Cell sizes accepted [m]: from a tenth of a millimetre to a kilometre.
RESOLUTION_RANGE = (1e-4, 1e3)


def _check_resolution(where: str, value: Any) -> float:
    v = _number(where, "resolution", value)
    if v <= 0:
        raise MapFormatError(f"{where}: resolution must be > 0 (metres per pixel), got {cut(value)}")
    low, high = RESOLUTION_RANGE
    if not low <= v <= high:
        raise MapFormatError(f"{where}: resolution = {cut(value)} metres per pixel is outside [{low:g}, {high:g}]")
    return v


def _check_thresholds(where: str, occupied_thresh: Any, free_thresh: Any) -> tuple[float, float]:
    occ = _number(where, "occupied_thresh", occupied_thresh)
    free = _number(where, "free_thresh", free_thresh)
    for key, v in (("occupied_thresh", occ), ("free_thresh", free)):
        if not 0.0 <= v <= 1.0:
            raise MapFormatError(f"{where}: {key} must be in [0, 1], got {v}")
    if free >= occ:
        raise MapFormatError(f"{where}: free_thresh ({free}) must be less than occupied_thresh ({occ})")
    return occ, free


def _check_origin(where: str, value: Any, allow_yaw: bool = True) -> tuple[float, float]:
    if not isinstance(value, (list, tuple)) or len(value) not in ((2, 3) if allow_yaw else (2,)):
        raise MapFormatError(f"{where}: origin must be a list [x, y, yaw], got {cut(value)}")
    x = _number(where, "origin x", value[0])
    y = _number(where, "origin y", value[1])
    if len(value) == 3:
        yaw = _number(where, "origin yaw", value[2])
        if abs(yaw) > 1e-9:
            raise MapFormatError(f"{where}: origin yaw must be 0 (rotated maps are not supported), got {yaw}")
    return x, y


def _check_negate(where: str, value: Any) -> bool:
    if value in (0, 1) and not isinstance(value, float):  # 0, 1, False, True
        return bool(value)
    raise MapFormatError(f"{where}: negate must be 0 or 1, got {cut(value)}")


# --------------------------------------------------------------------------- readers


#: The longest map YAML file read [characters]: a ROS map file is a few lines.
MAX_YAML_CHARS = 65536


class _MapYamlLoader(yaml.SafeLoader):
    """``yaml.safe_load`` with no aliases (``*name``: a few lines of them expand to gigabytes) and
    no duplicate keys (which YAML would resolve silently, last one wins)."""

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            raise yaml.composer.ComposerError(None, None, "aliases (*name) are not allowed in a map file",
                                              self.peek_event().start_mark)
        return super().compose_node(parent, index)

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:
        seen = set()
        for key_node, _ in node.value:
            key = key_node.value if isinstance(key_node, yaml.ScalarNode) else id(key_node)
            if key in seen:
                raise yaml.constructor.ConstructorError(None, None, f"duplicate key {cut(key)}", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep)


def read_ros_map(yaml_path: str | os.PathLike[str]) -> Grid:
    """Read a ROS ``map_server`` map (a YAML file beside an image).

    Parameters
    ----------
    yaml_path
        The YAML file. Required keys: ``image`` (path relative to the YAML's folder, or absolute),
        ``resolution`` (m/pixel, > 0), ``origin`` (``[x, y, yaw]`` of the lower-left pixel, yaw 0).
        Optional: ``mode`` (``trinary`` default, ``scale``, ``raw``), ``negate`` (0/1, default 0),
        ``occupied_thresh`` (default 0.65), ``free_thresh`` (default 0.25). Any other key is an
        error.

    Returns
    -------
    Grid
        Named after the YAML file's stem; unknown pixels are occupied.

    Raises
    ------
    MapFormatError
        When the YAML or the image is missing or malformed, or the map has no free cell.

    Examples
    --------
    A map written by :func:`write_ros_map` reads back as the same grid:

    >>> import tempfile
    >>> from troopers.maps import load_map
    >>> office = load_map("office")
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     grid = read_ros_map(write_ros_map(office, Path(tmp) / "office.yaml"))
    >>> grid.shape == office.shape and bool((grid.occupied == office.occupied).all())
    True
    """
    path = Path(yaml_path)
    where = cut_text(str(path), 200)
    _check_file(path, "map")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise MapFormatError(f"{where}: cannot read map file ({exc})") from None
    if len(text) > MAX_YAML_CHARS:
        raise MapFormatError(f"{where}: {len(text)} characters; a ROS map file is a few lines "
                             f"(at most {MAX_YAML_CHARS} characters are read)")
    try:
        data = yaml.load(text, Loader=_MapYamlLoader)  # noqa: S506 - a safe loader, stricter still
    except yaml.YAMLError as exc:
        raise MapFormatError(f"{where}: YAML syntax error: {cut_text(str(exc))}") from None
    if not isinstance(data, Mapping):
        raise MapFormatError(f"{where}: expected a YAML mapping of map keys, got {type(data).__name__}")
    unknown = sorted(str(k) for k in data if k not in ROS_KEYS)
    if unknown:
        raise MapFormatError(
            f"{where}: unknown key(s) {', '.join(unknown)}; allowed: {', '.join(sorted(ROS_KEYS))}"
        )
    for key in ("image", "resolution", "origin"):
        if key not in data:
            raise MapFormatError(f"{where}: missing required key {cut(key)}")
    image = data["image"]
    if not isinstance(image, str) or not image.strip():
        raise MapFormatError(f"{where}: image must be a file name, got {cut(image)}")
    resolution = _check_resolution(where, data["resolution"])
    origin = _check_origin(where, data["origin"])
    mode = data.get("mode", "trinary")
    if mode not in _MODES:
        raise MapFormatError(f"{where}: unknown mode {cut(mode)}; expected one of {', '.join(_MODES)}")
    negate = _check_negate(where, data.get("negate", 0))
    occ_t, free_t = _check_thresholds(where, data.get("occupied_thresh", 0.65), data.get("free_thresh", 0.25))
    image_path = Path(image)
    if not image_path.is_absolute():
        image_path = path.parent / image_path
    img = _open_image(image_path)
    classes = classify_image(
        img, mode=mode, negate=negate, occupied_thresh=occ_t, free_thresh=free_t, where=str(image_path)
    )
    return _to_grid(classes, resolution, origin, path.stem, where)


def read_image_map(
    path: str | os.PathLike[str],
    resolution: float,
    origin: tuple[float, float] = (0.0, 0.0),
    negate: bool = False,
    occupied_thresh: float = 0.65,
    free_thresh: float = 0.196,
) -> Grid:
    """Read a plain image as a map, with the ``trinary`` pixel rule of :func:`read_ros_map`.

    Parameters
    ----------
    path
        PNG, PGM, JPEG or any image Pillow reads.
    resolution
        Metres per pixel, > 0.
    origin
        World ``(x, y)`` of the image's lower-left corner.
    negate
        Dark means free instead of occupied.
    occupied_thresh, free_thresh
        Probability thresholds (strict comparisons).

    Returns
    -------
    Grid
        Named after the file's stem; unknown pixels are occupied.

    Raises
    ------
    MapFormatError
        For a missing or unreadable image, a bad parameter, or a map with no free cell.
    """
    p = Path(path)
    where = str(p)
    res = _check_resolution(where, resolution)
    org = _check_origin(where, origin, allow_yaw=False)
    occ_t, free_t = _check_thresholds(where, occupied_thresh, free_thresh)
    neg = _check_negate(where, negate)
    img = _open_image(p)
    classes = classify_image(img, mode="trinary", negate=neg, occupied_thresh=occ_t, free_thresh=free_t, where=where)
    return _to_grid(classes, res, org, p.stem, where)


# --------------------------------------------------------------------------- writer


def write_ros_map(grid: Grid, yaml_path: str | os.PathLike[str], image_name: str | None = None) -> Path:
    """Write ``grid`` as a ROS ``map_server`` map: an 8-bit image and its YAML.

    Free cells are written 254 and occupied cells 0 (the Grid has no unknown cells, so the
    conventional 205 never appears); the YAML says ``mode: trinary``, ``negate: 0``,
    ``occupied_thresh: 0.65``, ``free_thresh: 0.196`` and ``origin: [x, y, 0.0]``. Each file is
    written to a temporary file in the same folder and renamed into place, so an interrupted write
    leaves no half-written file; the image is written before the YAML that names it.

    Parameters
    ----------
    grid
        The map.
    yaml_path
        Where to write the YAML (its folder must exist).
    image_name
        Image file name relative to the YAML's folder; default: the YAML's stem with ``.png``.
        A ``.pgm`` name writes a PGM.

    Returns
    -------
    pathlib.Path
        ``yaml_path``.

    Raises
    ------
    MapFormatError
        When the image name has an unsupported suffix or the folder does not exist.
    """
    ypath = Path(yaml_path)
    if not ypath.parent.is_dir():
        raise MapFormatError(f"{ypath}: folder {ypath.parent} does not exist")
    name = image_name if image_name is not None else ypath.with_suffix(".png").name
    ipath = ypath.parent / name
    fmt = {".png": "PNG", ".pgm": "PPM"}.get(ipath.suffix.lower())
    if fmt is None:
        raise MapFormatError(f"{ipath}: image name must end in .png or .pgm")
    if not ipath.parent.is_dir():
        raise MapFormatError(f"{ipath}: folder {ipath.parent} does not exist")
    pixels = np.where(grid.occupied[::-1], _WRITE_OCCUPIED, _WRITE_FREE).astype(np.uint8)
    image = _io.BytesIO()
    Image.fromarray(pixels).save(image, format=fmt)  # 2-D uint8 -> mode "L"
    atomic_write_bytes(ipath, image.getvalue())
    ox, oy = grid.origin
    text = (
        f"image: {json.dumps(name)}\n"
        "mode: trinary\n"
        f"resolution: {float(grid.resolution)!r}\n"
        f"origin: [{float(ox)!r}, {float(oy)!r}, 0.0]\n"
        "negate: 0\n"
        f"occupied_thresh: {cut(_WRITE_OCCUPIED_THRESH)}\n"
        f"free_thresh: {cut(_WRITE_FREE_THRESH)}\n"
    )
    atomic_write_text(ypath, text)
    return ypath


# --------------------------------------------------------------------------- dispatcher


def parse_spec_value(text: str) -> Any:
    if "," in text:
        return tuple(parse_spec_value(t) for t in text.split(",") if t.strip())
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def _load_generated(spec: str) -> Grid:
    parts = spec.split(":")
    usage = "expected gen:KIND:SEED[:key=value...], e.g. gen:rooms:3"
    if len(parts) < 3:
        raise MapFormatError(f"map spec {cut(spec)}: {usage}")
    kind, seed_text = parts[1], parts[2]
    try:
        seed = int(seed_text)
    except ValueError:
        raise MapFormatError(f"map spec {cut(spec)}: seed {cut(seed_text)} is not an integer; {usage}") from None
    params: dict[str, Any] = {}
    for item in parts[3:]:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise MapFormatError(f"map spec {cut(spec)}: parameter {cut(item)} is not key=value; {usage}")
        params[key.strip()] = parse_spec_value(value.strip())
    return generate(kind, seed, **params)


def load_map(
    spec: str | os.PathLike[str],
    *,
    resolution: float | None = None,
    origin: tuple[float, float] = (0.0, 0.0),
) -> Grid:
    """Load a map from a file, a built-in scene name or a generator spec.

    Parameters
    ----------
    spec
        One of

        * a ``.yaml`` / ``.yml`` path: a ROS map (:func:`read_ros_map`);
        * an image path (``.png``, ``.pgm``, ``.jpg`` ...): :func:`read_image_map`, which needs
          ``resolution``;
        * a built-in scene name (:func:`~troopers.maps.builtin.builtin_names`);
        * ``"gen:KIND:SEED"`` with optional ``":key=value"`` parameters, e.g. ``"gen:rooms:3"``
          or ``"gen:cave:7:fill=0.4"`` (:func:`~troopers.maps.generate.generate`).
    resolution
        Metres per pixel of a plain image (an error for any other map, which has its own).
    origin
        World ``(x, y)`` of a plain image's lower-left corner (ignored otherwise).

    Returns
    -------
    Grid
        The map.

    Raises
    ------
    MapFormatError
        For anything that is not a readable map; an unknown name lists the built-in names.

    Examples
    --------
    >>> load_map("cup").name
    'cup'
    >>> load_map("gen:rooms:3").name
    'rooms-seed3'
    """
    text = os.fspath(spec)
    if not isinstance(text, str):
        raise MapFormatError(f"map spec must be a path or a name, got {cut(spec)}")
    if resolution is not None and Path(text).suffix.lower() not in IMAGE_SUFFIXES:
        raise MapFormatError(f"{cut_text(text, 200)}: a resolution applies to plain images only; "
                             "this map gives its own (leave --resolution / map.resolution out)")
    if not isinstance(spec, os.PathLike):
        if text.startswith("gen:"):
            return _load_generated(text)
        if text in BUILTIN_MAPS:
            return builtin_map(text)
    path = Path(text)
    suffix = path.suffix.lower()
    if suffix in YAML_SUFFIXES:
        return read_ros_map(path)
    if suffix in IMAGE_SUFFIXES:
        if resolution is None:
            raise MapFormatError(f"{path}: --resolution is needed for a plain image (metres per pixel)")
        return read_image_map(path, resolution, origin=origin)
    if path.is_file():
        raise MapFormatError(
            f"{path}: unsupported map file type {suffix or '(no suffix)'!r}; "
            f"use a .yaml ROS map or an image ({', '.join(sorted(IMAGE_SUFFIXES))})"
        )
    raise MapFormatError(
        f"unknown map {cut(text)}: not a map file, a built-in map ({', '.join(builtin_names())}) "
        f"or a generator spec gen:KIND:SEED (kinds: {', '.join(GENERATORS)})"
    )
