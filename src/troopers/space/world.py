"""The 3-D ground truth: a voxel scene with a flight band, reachability and the team's start.

Voxel arrays are indexed ``[z, y, x]``: a stack of 2-D layers, each laid out like the planar
grid (``[row = y, col = x]``, row 0 at the smallest y), layer 0 at the bottom; they are
C-contiguous. Positions inside the simulator are *voxel coordinates*: continuous ``(x, y, z)``
in voxel edges from the scene's corner, so that voxel ``[k, j, i]`` covers
``[i, i + 1) x [j, j + 1) x [k, k + 1)`` (as :mod:`troopers.grid` does with cells). World
coordinates are metres from the same corner, z up: ``metres = voxel coordinates * resolution``.

The *flight band* ``[floor, ceiling]`` (metres above the scene's bottom) is where the MAVs may
fly: a voxel is *flyable* when it is free and its whole z-range lies within the band. Outside the
scene counts as occupied, as in the planar code.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from ..errors import MapFormatError, ScenarioError, StartPositionError, cut

__all__ = ["VoxelWorld", "reachable_flyable", "deploy3d", "default_start", "MAX_VOXELS"]

#: The most voxels a scene may have (about 0.5 GB as a bool array).
MAX_VOXELS = 512 * 1024 * 1024

_TOL = 1e-9  # relative tolerance of the band's layer bounds (0.2 m / 0.1 m is not exactly 2)


@dataclass(frozen=True, eq=False)
class VoxelWorld:
    """A ground-truth voxel scene.

    Parameters
    ----------
    occupied
        ``bool [z, y, x]``, True where a voxel is solid; at least 2 voxels along each axis (kept
        C-contiguous; do not modify it afterwards: :attr:`flyable` and :attr:`truth` are
        computed once).
    resolution
        Voxel edge in metres (finite, > 0).
    name
        A label for reports.
    floor, ceiling
        The flight band in metres above the scene's bottom: ``0 <= floor < ceiling <= top``
        (``top`` = ``nz * resolution``; ``ceiling=None`` means the top). It must hold at least
        one whole layer of voxels.

    Raises
    ------
    MapFormatError
        When ``occupied`` is not a 3-D bool array of at least 2 voxels each way.
    ScenarioError
        When ``resolution``, ``floor`` or ``ceiling`` is out of range.

    Examples
    --------
    >>> occ = np.zeros((8, 6, 10), bool)
    >>> occ[0] = True                     # the ground
    >>> w = VoxelWorld(occ, 0.5, "box", floor=1.0, ceiling=3.0)
    >>> w.shape, w.size_m, w.band
    ((8, 6, 10), (5.0, 3.0, 4.0), (2, 5))
    >>> int(w.flyable.sum()) == 4 * 6 * 10
    True
    >>> w
    VoxelWorld(name='box', shape=(8, 6, 10), resolution=0.5, band=[1, 3] m)
    """

    occupied: np.ndarray
    resolution: float
    name: str = "voxels"
    floor: float = 0.0
    ceiling: float | None = None
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        occ = self.occupied
        if not isinstance(occ, np.ndarray) or occ.dtype != np.bool_:
            raise MapFormatError(f"scene {self.name!r}: occupied must be a bool numpy array [z, y, x], got "
                                 f"{type(occ).__name__} of dtype {getattr(occ, 'dtype', '?')}")
        if occ.ndim != 3:
            raise MapFormatError(f"scene {self.name!r}: occupied must be 3-D [z, y, x], got {occ.ndim}-D "
                                 f"of shape {occ.shape}")
        if min(occ.shape) < 2:
            raise MapFormatError(f"scene {self.name!r}: occupied must have at least 2 voxels along each axis, "
                                 f"got shape {occ.shape} (z, y, x)")
        if occ.size > MAX_VOXELS:
            raise MapFormatError(f"scene {self.name!r}: {occ.size} voxels, more than the limit of {MAX_VOXELS}")
        object.__setattr__(self, "occupied", np.ascontiguousarray(occ))
        res = _finite(self.name, "resolution", self.resolution)
        if res <= 0:
            raise ScenarioError(f"scene {self.name!r}: resolution must be > 0 (metres per voxel edge), "
                                f"got {cut(self.resolution)}")
        object.__setattr__(self, "resolution", res)
        top = occ.shape[0] * res
        floor = _finite(self.name, "floor", self.floor)
        ceiling = top if self.ceiling is None else _finite(self.name, "ceiling", self.ceiling)
        if not 0.0 <= floor < top:
            raise ScenarioError(f"scene {self.name!r}: floor = {cut(self.floor)} m must lie in [0, {top:g}) "
                                "(metres above the scene's bottom)")
        if not floor < ceiling <= top * (1 + _TOL):
            raise ScenarioError(f"scene {self.name!r}: ceiling = {cut(self.ceiling)} m must lie in "
                                f"({floor:g}, {top:g}] (above floor = {floor:g} m, at most the top)")
        object.__setattr__(self, "floor", floor)
        object.__setattr__(self, "ceiling", None if self.ceiling is None else min(ceiling, top))
        k_lo, k_hi = self.band
        if k_hi < k_lo:
            raise ScenarioError(f"scene {self.name!r}: the flight band [{floor:g}, {ceiling:g}] m holds no whole "
                                f"layer of {res:g} m voxels; widen it to at least one layer")

    def __repr__(self) -> str:
        ceiling = self.top if self.ceiling is None else self.ceiling
        return (f"VoxelWorld(name={self.name!r}, shape={self.shape}, resolution={self.resolution:g}, "
                f"band=[{self.floor:g}, {ceiling:g}] m)")

    @property
    def shape(self) -> tuple[int, int, int]:
        """``(nz, ny, nx)``."""
        return self.occupied.shape  # type: ignore[return-value]

    @property
    def size_m(self) -> tuple[float, float, float]:
        """Extents ``(x, y, z)`` in metres."""
        nz, ny, nx = self.shape
        return nx * self.resolution, ny * self.resolution, nz * self.resolution

    @property
    def top(self) -> float:
        """Height of the scene in metres."""
        return self.shape[0] * self.resolution

    @property
    def band(self) -> tuple[int, int]:
        """``(k_lo, k_hi)``: the first and last voxel layers (inclusive) whose z-range lies within
        the flight band."""
        ceiling = self.top if self.ceiling is None else self.ceiling
        k_lo = int(math.ceil(self.floor / self.resolution * (1 - _TOL) - _TOL))
        k_hi = min(int(math.floor(ceiling / self.resolution * (1 + _TOL) + _TOL)), self.shape[0]) - 1
        return max(k_lo, 0), k_hi

    @property
    def flyable(self) -> np.ndarray:
        """``bool [z, y, x]``: free voxels inside the flight band (computed once; do not modify)."""
        if "flyable" not in self._cache:
            k_lo, k_hi = self.band
            fly = np.zeros(self.shape, dtype=np.bool_)
            np.logical_not(self.occupied[k_lo : k_hi + 1], out=fly[k_lo : k_hi + 1])
            fly.flags.writeable = False
            self._cache["flyable"] = fly
        return self._cache["flyable"]

    @property
    def truth(self) -> np.ndarray:
        """``int8 [z, y, x]``: 0 free, 1 occupied, as the sensor kernels read it (computed once)."""
        if "truth" not in self._cache:
            t = self.occupied.view(np.int8)
            t = t.copy()
            t.flags.writeable = False
            self._cache["truth"] = t
        return self._cache["truth"]

    @property
    def origin(self) -> tuple[float, float, float]:
        """World position [m] of the scene's corner: voxel ``(0, 0, 0)``'s lower corner is the origin."""
        return (0.0, 0.0, 0.0)

    def to_world(self, p: np.ndarray) -> np.ndarray:
        """Voxel coordinates ``(n, 3)`` (or ``(3,)``) ``(x, y, z)`` to metres."""
        return np.asarray(p, dtype=np.float64) * self.resolution

    def to_cell_coords(self, p: np.ndarray) -> np.ndarray:
        """Metres ``(n, 3)`` (or ``(3,)``) ``(x, y, z)`` to voxel coordinates."""
        return np.asarray(p, dtype=np.float64) / self.resolution

    def inside(self, i: int, j: int, k: int) -> bool:
        """Whether the voxel ``(x=i, y=j, z=k)`` lies in the scene."""
        nz, ny, nx = self.shape
        return 0 <= i < nx and 0 <= j < ny and 0 <= k < nz

    def heights(self) -> np.ndarray:
        """``float [y, x]``: the top of the highest occupied voxel of each column in metres (0
        where a column is empty), for a top view."""
        occ = self.occupied
        nz = occ.shape[0]
        any_ = occ.any(axis=0)
        top = nz - np.argmax(occ[::-1], axis=0)
        return np.where(any_, top, 0).astype(np.float64) * self.resolution


def _finite(name: str, key: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ScenarioError(f"scene {name!r}: {key} must be a number, got {cut(value)}")
    v = float(value)
    if not math.isfinite(v):
        raise ScenarioError(f"scene {name!r}: {key} must be finite, got {cut(value)}")
    return v


def _voxel_index(starts: np.ndarray) -> np.ndarray:
    a = np.asarray(starts)
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != 3 or len(a) == 0:
        raise StartPositionError(f"starts must be an (n, 3) array of (x, y, z) voxel indices, got shape {a.shape}")
    if not np.issubdtype(a.dtype, np.integer):
        if not np.isfinite(a).all():
            raise StartPositionError("starts must be finite voxel coordinates")
        a = np.floor(a)
    return a.astype(np.int64)


def reachable_flyable(world: VoxelWorld, starts_voxel_idx: np.ndarray) -> np.ndarray:
    """Flyable voxels 6-connected to any start: the base of the explored fraction.

    Parameters
    ----------
    world
        The scene.
    starts_voxel_idx
        ``(n, 3)`` integer voxel indices in ``(x, y, z)`` order (the order of positions, not of
        the array); float voxel coordinates are floored to their voxel.

    Returns
    -------
    numpy.ndarray
        ``bool [z, y, x]``.

    Raises
    ------
    StartPositionError
        When a start is outside the scene or not flyable.
    """
    idx = _voxel_index(starts_voxel_idx)
    fly = world.flyable
    for i, j, k in idx:
        if not world.inside(i, j, k):
            raise StartPositionError(f"start voxel (x={i}, y={j}, z={k}) is outside the scene "
                                     f"{world.name!r} of {world.shape[2]} x {world.shape[1]} x {world.shape[0]} voxels")
        if not fly[k, j, i]:
            raise StartPositionError(f"start voxel (x={i}, y={j}, z={k}) of scene {world.name!r} is not flyable "
                                     f"({'inside a building' if world.occupied[k, j, i] else 'outside the flight band'})")
    k_lo, k_hi = world.band  # (nothing outside the band is flyable: label the band's layers only)
    labels, _ = ndimage.label(fly[k_lo : k_hi + 1])  # 6-connectivity: the default structure
    keep = np.unique(labels[idx[:, 2] - k_lo, idx[:, 1], idx[:, 0]])
    out = np.zeros(world.shape, dtype=np.bool_)
    band = out[k_lo : k_hi + 1]
    for label in keep:
        band |= labels == label
    return out


def default_start(world: VoxelWorld, clearance: float = 2.0) -> tuple[float, float, float]:
    """The default start point in metres: on the layer one voxel above the band's floor (its
    floor layer when the band holds one layer), the centre of the flyable voxel closest to the
    scene's corner ``(0, 0)`` among those at least ``clearance`` metres from anything not
    flyable on that layer (the roomiest voxels of the layer when none is that clear).

    Raises
    ------
    StartPositionError
        When that layer has no flyable voxel.
    """
    k_lo, k_hi = world.band
    k = min(k_lo + 1, k_hi)
    layer = world.flyable[k]
    if not layer.any():
        raise StartPositionError(f"scene {world.name!r}: no flyable voxel on layer z={k} to start from")
    clear = ndimage.distance_transform_edt(np.pad(layer, 1, constant_values=False))[1:-1, 1:-1] * world.resolution
    ok = clear >= min(clearance, clear.max())
    jj, ii = np.nonzero(ok)
    best = np.argmin((ii + 0.5) ** 2 + (jj + 0.5) ** 2)
    return tuple(float(v) for v in (np.array([ii[best], jj[best], k]) + 0.5) * world.resolution)  # type: ignore[return-value]


def deploy3d(world: VoxelWorld, n: int, rng: np.random.Generator,
             near: tuple[float, float, float] | None = None, spread: float = 2.0) -> np.ndarray:
    """Start positions of ``n`` MAVs, clustered around one point.

    The team is drawn with ``rng`` over distinct flyable voxels within ``spread`` metres of the
    point that are 6-connected to the point's voxel (through flyable voxels within the window);
    the MAVs stand at voxel centres.

    Parameters
    ----------
    world
        The scene.
    n
        Team size (>= 1).
    rng
        The run's random generator.
    near
        The point ``(x, y, z)`` in metres; ``None``: :func:`default_start`.
    spread
        Radius of the cluster in metres (> 0).

    Returns
    -------
    numpy.ndarray
        ``(n, 3)`` positions in metres.

    Raises
    ------
    StartPositionError
        When the point is outside the scene, inside a building or outside the flight band, or
        fewer than ``n`` voxels are available.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise StartPositionError(f"number of MAVs = {cut(n)}: must be an integer >= 1")
    if isinstance(spread, bool) or not (isinstance(spread, numbers.Real) and math.isfinite(spread) and spread > 0):
        raise StartPositionError(f"start spread = {cut(spread)}: must be > 0 (metres)")
    if near is None:
        near = default_start(world)
    try:
        p = np.asarray(near, dtype=np.float64).reshape(3)
    except (TypeError, ValueError):
        raise StartPositionError(f"start point {cut(near)}: must be (x, y, z) in metres") from None
    where = f"start ({p[0]:g}, {p[1]:g}, {p[2]:g}) m"
    if not np.isfinite(p).all():
        raise StartPositionError(f"{where}: must be finite")
    i0, j0, k0 = (int(v) for v in np.floor(p / world.resolution))
    sx, sy, sz = world.size_m
    if not world.inside(i0, j0, k0):
        raise StartPositionError(f"{where} is outside the scene {world.name!r} "
                                 f"(x in [0, {sx:g}], y in [0, {sy:g}], z in [0, {sz:g}])")
    if world.occupied[k0, j0, i0]:
        raise StartPositionError(f"{where} is inside a building of scene {world.name!r}")
    if not world.flyable[k0, j0, i0]:
        ceiling = world.top if world.ceiling is None else world.ceiling
        raise StartPositionError(f"{where} is outside the flight band [{world.floor:g}, {ceiling:g}] m "
                                 f"(whole voxels of {world.resolution:g} m) of scene {world.name!r}")
    m = int(math.ceil(spread / world.resolution)) + 1
    nz, ny, nx = world.shape
    lo = np.array([max(0, k0 - m), max(0, j0 - m), max(0, i0 - m)])
    window = world.flyable[lo[0] : k0 + m + 1, lo[1] : j0 + m + 1, lo[2] : i0 + m + 1]
    labels, _ = ndimage.label(window)
    kk, jj, ii = np.nonzero(labels == labels[k0 - lo[0], j0 - lo[1], i0 - lo[2]])
    centres = (np.stack([ii + lo[2], jj + lo[1], kk + lo[0]], axis=1) + 0.5) * world.resolution
    centres = centres[np.linalg.norm(centres - p, axis=1) <= spread]
    if len(centres) < n:
        raise StartPositionError(f"only {len(centres)} flyable voxels within {spread:g} m of the {where}: "
                                 f"cannot place {n} MAVs")
    pick = rng.choice(len(centres), size=int(n), replace=False)
    return centres[np.sort(pick)]
