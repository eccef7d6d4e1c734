"""The team: deployment, the communication graph and its sub-teams.

Robots within ``comm_range`` of one another are linked; each connected component of that graph is
a sub-team whose members share one belief map (Renzaglia & Martinelli 2010, section III-C: the only
requirement is good communication inside each sub-team). With the default unlimited range the
whole team is one sub-team, the paper's base case.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit
from scipy import ndimage

from .errors import StartPositionError
from .grid import Grid
from .segment import EPS_MOVE, NO_HIT, axis_start, segment_hit, segment_hit3

__all__ = ["Deployment", "deploy", "reachable_free", "components", "radio_links", "pairwise_line_of_sight", "by_team",
           "walls_crossed", "pairwise_walls", "received_power", "radio_shadowing"]


@dataclass(frozen=True)
class Deployment:
    """Where the team starts, in world metres.

    Either one point per robot (``points`` of length ``robots``), or a single point around which
    the whole team is drawn at distinct free cells within ``spread`` metres, using the seed;
    cells at least ``clearance`` metres from any wall are preferred while there are enough.
    """

    points: tuple[tuple[float, float], ...]
    robots: int
    spread: float = 1.0
    clearance: float = 0.25

    def __post_init__(self) -> None:
        if self.robots < 1:
            raise StartPositionError(f"robots = {self.robots}: must be >= 1")
        if len(self.points) not in (1, self.robots):
            raise StartPositionError(
                f"{len(self.points)} start points for {self.robots} robots: give one point "
                "(the team deploys around it) or one point per robot"
            )
        if not (self.spread > 0 and math.isfinite(self.spread)):
            raise StartPositionError(f"start spread = {self.spread}: must be > 0 (metres)")


def _check_free(grid: Grid, x: float, y: float) -> tuple[int, int]:
    r, c = grid.world_to_cell(x, y)
    if not grid.inside(r, c):
        raise StartPositionError(
            f"start ({x:g}, {y:g}) m is outside the map "
            f"(x in [{grid.origin[0]:g}, {grid.origin[0] + grid.width_m:g}], "
            f"y in [{grid.origin[1]:g}, {grid.origin[1] + grid.height_m:g}])"
        )
    if grid.occupied[r, c]:
        raise StartPositionError(f"start ({x:g}, {y:g}) m is inside a wall of map '{grid.name}'")
    return r, c


def deploy(grid: Grid, deployment: Deployment, rng: np.random.Generator) -> np.ndarray:
    """Resolve a deployment to ``(robots, 2)`` world positions (metres).

    Explicit points are used as given (each must be free). A single point spreads the team over
    distinct free cells within ``spread`` of it that are connected to the point's cell, drawn
    with ``rng``; the robots stand at cell centres.
    """
    if len(deployment.points) == deployment.robots:
        for x, y in deployment.points:
            _check_free(grid, x, y)
        return np.array(deployment.points, dtype=np.float64)
    x, y = deployment.points[0]
    r0, c0 = _check_free(grid, x, y)
    n = int(math.ceil(deployment.spread / grid.resolution))
    m = n + int(math.ceil(deployment.clearance / grid.resolution)) + 1  # margin for the clearance
    r_lo, c_lo = max(0, r0 - m), max(0, c0 - m)
    window = grid.free[r_lo : r0 + m + 1, c_lo : c0 + m + 1]
    labels, _ = ndimage.label(window)
    rr, cc = np.nonzero(labels == labels[r0 - r_lo, c0 - c_lo])
    clear = ndimage.distance_transform_edt(np.pad(window, 1, constant_values=False))[1:-1, 1:-1][rr, cc]
    centres = grid.to_world(np.stack([cc + c_lo + 0.5, rr + r_lo + 0.5], axis=1))
    near = np.hypot(centres[:, 0] - x, centres[:, 1] - y) <= deployment.spread
    roomy = near & (clear * grid.resolution >= deployment.clearance)
    centres = centres[roomy] if roomy.sum() >= deployment.robots else centres[near]
    if len(centres) < deployment.robots:
        raise StartPositionError(
            f"only {len(centres)} free cells within {deployment.spread:g} m of ({x:g}, {y:g}): "
            f"cannot place {deployment.robots} robots"
        )
    pick = rng.choice(len(centres), size=deployment.robots, replace=False)
    return centres[np.sort(pick)]


def reachable_free(grid: Grid, starts_rc: np.ndarray) -> np.ndarray:
    """Free cells 4-connected to any start cell: the base of the explored fraction."""
    labels, _ = ndimage.label(grid.free)
    keep = np.unique(labels[starts_rc[:, 0], starts_rc[:, 1]])
    return np.isin(labels, keep[keep > 0])


def pairwise_line_of_sight(truth: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """``(n, n)`` mask of robot pairs (cell coordinates ``cells``, ``(n, d)``) whose segment
    crosses no occupied cell of ``truth`` (a planar map or a voxel scene, whose every layer
    counts: radio and sight are not held to the flight band)."""
    cells = np.ascontiguousarray(cells, dtype=np.float64)
    if truth.ndim == 2:  # (the planar traversal, where it measures faster)
        return _sight_plane(truth, cells)
    return _sight_layers(truth, cells)


@njit(cache=True)
def _sight_plane(truth: np.ndarray, xy: np.ndarray) -> np.ndarray:
    n = xy.shape[0]
    out = np.ones((n, n), dtype=np.bool_)
    for i in range(n):
        for j in range(i + 1, n):
            free = segment_hit(truth, xy[i, 0], xy[i, 1], xy[j, 0], xy[j, 1], False, EPS_MOVE)[0] == NO_HIT
            out[i, j] = free
            out[j, i] = free
    return out


@njit(cache=True)
def _sight_layers(truth: np.ndarray, p: np.ndarray) -> np.ndarray:
    n = p.shape[0]
    top = truth.shape[0] - 1
    out = np.ones((n, n), dtype=np.bool_)
    for i in range(n):
        for j in range(i + 1, n):
            free = segment_hit3(truth, 0, top, p[i, 0], p[i, 1], p[i, 2], p[j, 0], p[j, 1], p[j, 2], EPS_MOVE)[0] \
                == NO_HIT
            out[i, j] = free
            out[j, i] = free
    return out


@njit(cache=True)
def _walls_crossed(flat: np.ndarray, size: np.ndarray, p0: np.ndarray, p1: np.ndarray) -> int:
    """Walls (runs of occupied cells, entered from a free one; outside counts as occupied) the
    segment ``p0 -> p1`` (cell coordinates, ``(x, y)`` or ``(x, y, z)``) crosses, through the map
    ``flat`` of ``size`` cells along x, y (, z): the cells it passes through in order (Amanatides
    & Woo; at a tie of boundaries, the last axis steps first)."""
    d = size.shape[0]
    c = np.empty(d, dtype=np.int64)
    e = np.empty(d, dtype=np.int64)
    step = np.empty(d, dtype=np.int64)
    t_delta = np.empty(d)
    t_max = np.empty(d)
    stride = np.ones(d, dtype=np.int64)
    n_steps = 1
    for a in range(d):
        if a > 0:
            stride[a] = stride[a - 1] * size[a - 1]
        c[a] = int(math.floor(p0[a]))
        e[a] = int(math.floor(p1[a]))
        step[a], t_delta[a], t_max[a] = axis_start(p0[a], c[a], p1[a] - p0[a])
        n_steps += abs(e[a] - c[a])
    walls = 0
    inside = False
    for _ in range(n_steps):
        occupied = False
        index = 0
        for a in range(d):
            if c[a] < 0 or c[a] >= size[a]:
                occupied = True
            else:
                index += c[a] * stride[a]
        occupied = occupied or flat[index] != 0
        if occupied and not inside:
            walls += 1
        inside = occupied
        done = True
        for a in range(d):
            if c[a] != e[a]:
                done = False
        if done:
            break
        best = 0
        for a in range(1, d):
            if t_max[a] <= t_max[best]:
                best = a
        c[best] += step[best]
        t_max[best] += t_delta[best]
    return walls


@njit(cache=True)
def _pairwise_walls(flat: np.ndarray, size: np.ndarray, cells: np.ndarray, within: float) -> np.ndarray:
    n, d = cells.shape
    out = np.zeros((n, n), dtype=np.int64)
    for i in range(n):
        for j in range(i + 1, n):
            d2 = 0.0
            for a in range(d):
                d2 += (cells[i, a] - cells[j, a]) ** 2
            if d2 > within * within:
                continue
            k = _walls_crossed(flat, size, cells[i], cells[j])
            out[i, j] = k
            out[j, i] = k
    return out


def walls_crossed(truth: np.ndarray, p0: Any, p1: Any) -> int:
    """Walls (runs of occupied cells, entered from a free one) the segment between the points
    ``p0`` and ``p1`` crosses: cell coordinates ``(x, y)`` on a planar map ``truth [row, col]``,
    ``(x, y, z)`` in a voxel scene ``truth [z, y, x]`` (the multi-wall radio model's walls)."""
    return int(_walls_crossed(np.ascontiguousarray(truth).reshape(-1), np.array(truth.shape[::-1], dtype=np.int64),
                              np.asarray(p0, dtype=np.float64), np.asarray(p1, dtype=np.float64)))


def pairwise_walls(truth: np.ndarray, cells: np.ndarray, within: float = math.inf) -> np.ndarray:
    """``(n, n)`` walls crossed between every pair of robots (cell coordinates ``cells``, ``(n, d)``)
    at most ``within`` cells apart (0 for the pairs farther apart: no radio link is asked of them)."""
    return _pairwise_walls(np.ascontiguousarray(truth).reshape(-1), np.array(truth.shape[::-1], dtype=np.int64),
                           np.ascontiguousarray(cells, dtype=np.float64), float(within))

def received_power(distance_m: np.ndarray, walls: np.ndarray, config: Any, shadowing_db: np.ndarray | float = 0.0
                   ) -> np.ndarray:
    """Received power [dBm] by the multi-wall model (COST 231, Damosso 1999, ch. 4.7): transmit
    power minus the log-distance path loss ``L0 + 10 n log10(d / 1 m)`` (``d`` at least 1 m), the
    wall losses and the shadowing, with ``config``'s ``radio_*`` settings.

    >>> from troopers.params import SimConfig
    >>> received_power(np.array([1.0, 10.0, 10.0]), np.array([0, 0, 2]), SimConfig(radio="multiwall")).tolist()
    [-40.0, -60.0, -66.8]
    """
    d = np.maximum(np.asarray(distance_m, dtype=np.float64), 1.0)
    loss = config.radio_ref_loss + 10.0 * config.radio_exponent * np.log10(d) + config.radio_wall_loss * walls
    return config.radio_tx_power - loss - shadowing_db


def radio_shadowing(config: Any, n: int, seed: np.random.SeedSequence) -> np.ndarray | float:
    """The shadowing [dB] of each pair of robots for a run: symmetric, drawn once from ``seed``
    (log-normal: normal in dB, standard deviation ``radio_shadowing``); 0 without it."""
    if config.radio != "multiwall" or config.radio_shadowing == 0.0:
        return 0.0
    draw = np.triu(np.random.default_rng(seed).normal(0.0, config.radio_shadowing, (n, n)), 1)
    return draw + draw.T


def radio_links(xy: np.ndarray, teams: np.ndarray, comm_range: float, usable: np.ndarray | None = None) -> np.ndarray:
    """Pairs ``(i, j)``, ``i < j``, of robots of one sub-team (``teams >= 0``) within ``comm_range``
    of each other (as :func:`components` links them), and where ``usable`` (``bool (n, n)``, e.g.
    :func:`pairwise_line_of_sight`) allows.

    >>> radio_links(np.array([[0.0, 0], [3, 0], [9, 0]]), np.array([0, 0, 1]), 5.0).tolist()
    [[0, 1]]
    """
    i, j = np.triu_indices(len(xy), 1)
    near = (teams[i] >= 0) & (teams[i] == teams[j]) & (np.hypot.reduce(xy[i] - xy[j], axis=-1) <= comm_range)
    if usable is not None:
        near &= usable[i, j]
    return np.stack([i[near], j[near]], axis=1)


def components(xy: np.ndarray, active: np.ndarray, comm_range: float, usable: np.ndarray | None = None) -> np.ndarray:
    """Sub-team label per robot: connected components of the graph of links within ``comm_range``.

    ``usable`` optionally masks the links that work this step (walls, random loss). Inactive
    (lost) robots get label -1. Labels are numbered by their lowest robot index, so a partition
    that does not change keeps its labels.

    Examples
    --------
    >>> xy = np.array([[0.0, 0.0], [1.0, 0.0], [5.0, 0.0]])
    >>> components(xy, np.array([True, True, True]), 2.0).tolist()
    [0, 0, 1]
    """
    n = len(xy)
    labels = np.full(n, -1, dtype=np.int64)
    idx = np.flatnonzero(active)
    if len(idx) == 0:
        return labels
    if math.isinf(comm_range) and usable is None:
        labels[idx] = 0
        return labels
    from scipy.sparse.csgraph import connected_components  # (only a limited radio needs it: imported late)

    d = np.hypot.reduce(xy[idx, None, :] - xy[None, idx, :], axis=-1)  # (planar or 3-d positions)
    adj = d <= comm_range
    if usable is not None:
        adj &= usable[np.ix_(idx, idx)]
    _, lab = connected_components(adj, directed=False)
    first: dict[int, int] = {}
    for k, lb in enumerate(lab):
        first.setdefault(int(lb), len(first))
        labels[idx[k]] = first[int(lb)]
    return labels


def by_team(team: np.ndarray, robots: np.ndarray, n_teams: int) -> list[tuple[int, np.ndarray]]:
    """``robots`` grouped by their sub-team label ``team[robot]``, in label order; with a single
    sub-team (``n_teams == 1``) the one group costs nothing."""
    if n_teams == 1:
        return [(0, robots)] if len(robots) else []
    labels = team[robots]
    return [(int(t), robots[labels == t]) for t in np.unique(labels)]
