"""Voxel scene files, and the scene specs the command line takes.

The file format is a NumPy ``.npz`` archive (``numpy.savez_compressed``, read without pickle):

=============  ==========================================================================
key            value
=============  ==========================================================================
``occupied``   ``bool`` or ``uint8`` (0 / 1) array ``[z, y, x]`` (layer 0 at the bottom)
``resolution`` scalar: metres per voxel edge
``floor``      optional scalar: the flight band's floor, metres above the bottom (0)
``ceiling``    optional scalar: the flight band's ceiling (the top of the scene)
``name``       optional string (the file's stem)
=============  ==========================================================================

A scene spec is either such a file's path or ``gen:city:SEED[:key=value...]``
(:func:`~troopers.space.city.city`; values are read as integers, numbers, or comma-separated
pairs such as ``street_m=8,12``).
"""

from __future__ import annotations

import io
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from .._files import atomic_write_bytes
from ..errors import MapFormatError, ScenarioError, cut, cut_text
from ..maps.io import parse_spec_value
from ..scene_names import SCENE_KIND_NAMES, SCENE_SUFFIXES, is_scene_spec
from .city import city
from .world import MAX_VOXELS, VoxelWorld

__all__ = ["load_voxels", "save_voxels", "load_scene", "is_scene_spec", "SCENE_SUFFIXES", "SCENE_KINDS"]

#: The generators of the 3-D scene kinds (``gen:KIND:SEED``, :data:`troopers.scene_names.SCENE_KIND_NAMES`).
SCENE_KINDS = {"city": city}
assert tuple(SCENE_KINDS) == SCENE_KIND_NAMES

_KEYS = ("occupied", "resolution", "floor", "ceiling", "name")


def _where(path: Path) -> str:
    return cut_text(str(path), 200)


def _header_shape(zf: zipfile.ZipFile, where: str) -> tuple[tuple[int, ...], np.dtype]:
    """Shape and dtype of ``occupied.npy`` read from its header, before the array is decoded."""
    try:
        with zf.open("occupied.npy") as fh:
            version = np.lib.format.read_magic(fh)
            if version == (1, 0):
                shape, _, dtype = np.lib.format.read_array_header_1_0(fh)
            elif version == (2, 0):
                shape, _, dtype = np.lib.format.read_array_header_2_0(fh)
            else:
                raise ValueError(f"unsupported .npy format version {version}")
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, KeyError, SyntaxError, TypeError) as exc:
        raise MapFormatError(f"{where}: occupied is not a readable array ({cut_text(str(exc), 120)})") from None
    return shape, dtype


def _scalar(where: str, data: Any, key: str) -> float:
    a = data[key]
    if a.shape != () or a.dtype.kind not in "iuf":
        raise MapFormatError(f"{where}: {key} must be a scalar number, got an array of dtype {a.dtype} "
                             f"and shape {a.shape}")
    v = float(a)
    if not np.isfinite(v):
        raise MapFormatError(f"{where}: {key} must be finite, got {v}")
    return v


def load_voxels(path: str | os.PathLike[str]) -> VoxelWorld:
    """Read a voxel scene file (the format of this module).

    Raises
    ------
    MapFormatError
        When the file is missing, not an ``.npz`` archive, lacks ``occupied`` or
        ``resolution``, holds a wrong dtype, shape or value, or describes no valid scene.

    Examples
    --------
    >>> import tempfile
    >>> occ = np.zeros((4, 5, 6), bool); occ[0] = True
    >>> with tempfile.TemporaryDirectory() as d:
    ...     _ = save_voxels(VoxelWorld(occ, 0.25, "tiny"), f"{d}/tiny.npz")
    ...     load_voxels(f"{d}/tiny.npz").shape
    (4, 5, 6)
    """
    path = Path(path)
    where = _where(path)
    try:
        return _read(path, where)
    except (MapFormatError, MemoryError):
        raise
    except Exception as exc:  # a damaged archive: zlib, zipfile, struct or numpy errors of any kind
        raise MapFormatError(f"{where}: not a readable voxel file ({type(exc).__name__}: "
                             f"{cut_text(str(exc), 160)})") from None


def _read(path: Path, where: str) -> VoxelWorld:
    try:
        if not path.is_file():
            raise MapFormatError(f"{where}: voxel file not found" if not path.exists() else f"{where}: not a file")
        zf = zipfile.ZipFile(path)
    except zipfile.BadZipFile:
        raise MapFormatError(f"{where}: not a voxel file (an .npz archive; this is not a zip file)") from None
    except OSError as exc:
        raise MapFormatError(f"{where}: cannot open the voxel file ({exc.strerror or type(exc).__name__})") from None
    with zf:
        names = {n[:-4] for n in zf.namelist() if n.endswith(".npy")}
        for key in ("occupied", "resolution"):
            if key not in names:
                raise MapFormatError(f"{where}: voxel file lacks the key {key!r} (it holds "
                                     f"{', '.join(sorted(names)) or 'no arrays'}; needed: occupied, resolution)")
        extra = sorted(names - set(_KEYS))
        if extra:
            raise MapFormatError(f"{where}: unknown key(s) {', '.join(extra)}; allowed: {', '.join(_KEYS)}")
        shape, dtype = _header_shape(zf, where)
        if len(shape) != 3:
            raise MapFormatError(f"{where}: occupied must be a 3-D array [z, y, x], got shape {shape}")
        if dtype not in (np.dtype(np.bool_), np.dtype(np.uint8)):
            raise MapFormatError(f"{where}: occupied must be bool or uint8 (0 / 1), got dtype {dtype}")
        if int(np.prod(shape)) > MAX_VOXELS:
            raise MapFormatError(f"{where}: {int(np.prod(shape))} voxels, more than the limit of {MAX_VOXELS}")
    try:
        with np.load(path, allow_pickle=False) as data:
            occ = data["occupied"]
            res = _scalar(where, data, "resolution")
            floor = _scalar(where, data, "floor") if "floor" in names else 0.0
            ceiling = _scalar(where, data, "ceiling") if "ceiling" in names else None
            if "name" in names:
                a = data["name"]
                if a.shape != () or a.dtype.kind != "U":
                    raise MapFormatError(f"{where}: name must be a string, got dtype {a.dtype}, shape {a.shape}")
                name = str(a)
            else:
                name = path.stem
    except MapFormatError:
        raise
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, KeyError, TypeError) as exc:
        raise MapFormatError(f"{where}: cannot read the voxel file ({cut_text(str(exc), 160)})") from None
    if occ.dtype == np.uint8:
        if occ.size and occ.max() > 1:
            raise MapFormatError(f"{where}: occupied as uint8 must hold only 0 and 1, found {int(occ.max())}")
        occ = occ.view(np.bool_)
    try:
        return VoxelWorld(np.ascontiguousarray(occ), res, name, floor=floor, ceiling=ceiling)
    except (MapFormatError, ScenarioError) as exc:
        raise MapFormatError(f"{where}: {exc}") from None


def save_voxels(world: VoxelWorld, path: str | os.PathLike[str]) -> Path:
    """Write ``world`` to ``path`` (compressed ``.npz``; atomic: a reader never sees half a file).

    Returns the path written.
    """
    path = Path(path)
    arrays: dict[str, Any] = {"occupied": world.occupied, "resolution": np.float64(world.resolution),
                              "floor": np.float64(world.floor), "name": np.array(world.name)}
    if world.ceiling is not None:
        arrays["ceiling"] = np.float64(world.ceiling)
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    atomic_write_bytes(path, buf.getvalue())
    return path


def load_scene(spec: str | os.PathLike[str]) -> VoxelWorld:
    """Load a 3-D scene from a voxel file or a generator spec ``gen:city:SEED[:key=value...]``.

    Raises
    ------
    MapFormatError
        For a bad file or a malformed spec.
    ScenarioError
        For a generator parameter out of range or unknown.

    Examples
    --------
    >>> load_scene("gen:city:4:nx=64:ny=48:nz=16:street_m=6,8").shape
    (16, 48, 64)
    """
    text = os.fspath(spec)
    if not isinstance(text, str):
        raise MapFormatError(f"scene spec must be a path or gen:city:SEED, got {cut(spec)}")
    if not isinstance(spec, os.PathLike) and text.startswith("gen:"):
        usage = "expected gen:city:SEED[:key=value...], e.g. gen:city:3 or gen:city:3:nx=200:ny=200"
        parts = text.split(":")
        if len(parts) < 3:
            raise MapFormatError(f"scene spec {cut(text)}: {usage}")
        kind, seed_text = parts[1], parts[2]
        if kind not in SCENE_KINDS:
            raise MapFormatError(f"scene spec {cut(text)}: unknown 3-D generator {kind!r}; "
                                 f"kinds: {', '.join(SCENE_KINDS)}")
        try:
            seed = int(seed_text)
        except ValueError:
            raise MapFormatError(f"scene spec {cut(text)}: seed {cut(seed_text)} is not an integer; {usage}") from None
        params: dict[str, Any] = {}
        for item in parts[3:]:
            key, sep, value = item.partition("=")
            if not sep or not key.strip():
                raise MapFormatError(f"scene spec {cut(text)}: parameter {cut(item)} is not key=value; {usage}")
            params[key.strip()] = parse_spec_value(value.strip())
        return SCENE_KINDS[kind](seed, **params)
    path = Path(text)
    if path.suffix.lower() in SCENE_SUFFIXES:
        return load_voxels(path)
    raise MapFormatError(f"unknown scene {cut(text)}: not a voxel file ({', '.join(SCENE_SUFFIXES)}) "
                         f"or a generator spec gen:KIND:SEED (kinds: {', '.join(SCENE_KINDS)})")
