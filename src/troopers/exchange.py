"""Map sharing over links of limited rate and latency: maps are sent, not merged by magic.

With a finite ``link_rate`` [bytes/s] or a ``link_latency`` > 0 s, every robot keeps its own map
and plans on it. It appends every cell it learns, by its own scan or from a message, to its log.
Every step, over each radio link ``i -> j`` that works (range, walls, the radio model, losses:
:meth:`troopers.loop.TeamLoop.links`), robot ``i`` first sends its pose and role
(:data:`POSE_BYTES`), then the cells of its log that it has not yet sent to ``j``, oldest first,
as many as the link's credit pays for: the credit grows by ``link_rate * dt`` each step the link
works and is spent on what is sent (a link with nothing to send keeps one step's worth; a link
that fails loses its credit). A message arrives ``link_latency`` later; ``j`` keeps the cells it
did not know and logs them, so they travel on, hop by hop, to the rest of its sub-team in the
next steps (a robot does not send a cell back to the robot it had it from; a cell two robots
both forward to a third is sent twice, as in any simple flooding). A message sent to a robot
lost before it arrives is lost.

A message of ``k`` cells costs :func:`message_bytes`: a header of :data:`HEADER_BYTES`, 6 bytes per
run of consecutive flat cell indices (4 for the first index, 2 for the length, a run of more than
65,535 cells counting as several), and 2 bits per cell for its state (free or occupied).

The age of what robot ``i`` knows of robot ``j``'s map is ``t - tau``, ``tau`` the time ``j``
learned the oldest cell of its log that ``i`` does not know yet (0 when ``i`` knows all ``j``
does); :meth:`MapExchange.mean_age` averages it over every step and ordered pair of active robots.

Roles and sub-teams still follow the radio at once (poses and roles are small); only the maps
wait for their bytes. The simulator's default, an unlimited rate with no latency, merges the maps
of a sub-team as the paper's robots do, and no bytes are counted.
"""

from __future__ import annotations

import bisect
import heapq
import math
from typing import Any, Callable

import numpy as np
from numba import njit

__all__ = ["MapExchange", "message_bytes", "HEADER_BYTES", "POSE_BYTES", "RUN_BYTES", "MAX_RUN"]

HEADER_BYTES = 8  # sender, receiver and cell count of a message
POSE_BYTES = 16  # a robot's position, heading and role, every step, on every link
RUN_BYTES = 6  # a run of consecutive cells: 4-byte first index, 2-byte length
MAX_RUN = 65535  # cells a run's length can count


def message_bytes(cells: np.ndarray) -> int:
    """The encoded size [bytes] of a message of the flat cells ``cells`` (the module docstring).

    >>> message_bytes(np.array([7, 5, 6, 9]))  # runs 5-7 and 9, 4 cells of 2 bits
    21
    """
    k = len(cells)
    if k == 0:
        return 0
    s = np.sort(np.asarray(cells, dtype=np.int64))
    breaks = np.flatnonzero(np.diff(s) != 1)
    lengths = np.diff(np.concatenate([[-1], breaks, [k - 1]]))
    runs = int(np.sum((lengths + MAX_RUN - 1) // MAX_RUN))
    return HEADER_BYTES + RUN_BYTES * runs + (2 * k + 7) // 8


@njit(cache=True)
def _longest_prefix(pending: np.ndarray, hi: int, credit: float, present: np.ndarray) -> tuple[int, int]:
    """The longest prefix of ``pending[:hi]`` (distinct flat cells) whose message costs at most
    ``credit``, and that cost, counting runs as cells are added (one pass; a run longer than
    :data:`MAX_RUN` is not split here, so the caller checks the answer). ``present`` is all False
    before and after."""
    n = present.shape[0]
    runs = 0
    best = 0
    best_size = 0
    for k in range(hi):
        v = pending[k]
        left = v > 0 and present[v - 1]
        right = v + 1 < n and present[v + 1]
        if left and right:
            runs -= 1
        elif not left and not right:
            runs += 1
        present[v] = True
        size = HEADER_BYTES + RUN_BYTES * runs + (2 * (k + 1) + 7) // 8
        if size <= credit:
            best = k + 1
            best_size = size
    for k in range(hi):
        present[pending[k]] = False
    return best, best_size


@njit(cache=True)
def _first_unknown(known: np.ndarray, log: np.ndarray, start: int, end: int) -> int:
    """The first index in ``log[start:end]`` whose cell ``known`` (flat) does not know; ``end`` if none."""
    k = start
    while k < end and known[log[k]] >= 0:
        k += 1
    return k


class MapExchange:
    """The logs, credits and messages in flight of ``n`` robots' maps (the module docstring).

    Parameters
    ----------
    n
        Robots.
    rate
        Bytes per second a link carries (``inf``: what is pending goes at once).
    latency
        Seconds from sending to arrival.
    dt
        The simulation's step [s].
    cells
        Cells of a map.
    """

    def __init__(self, n: int, rate: float, latency: float, dt: float, cells: int):
        self.n = n
        self.rate = float(rate)
        self.latency = float(latency)
        self.dt = float(dt)
        index = np.int32 if cells < 2**31 else np.int64  # 4 bytes a logged cell
        self._logs = [np.empty(1024, dtype=index) for _ in range(n)]
        self._sources = [np.empty(1024, dtype=np.int16 if n < 2**15 else np.int32) for _ in range(n)]  # -1: a scan
        self._chunks: list[list[tuple[int, float]]] = [[] for _ in range(n)]  # where each scan or message starts, when
        self._known_to = np.zeros((n, n), dtype=np.int64)  # i knows robot j's log up to this entry
        self._age_sum = 0.0
        self._pair_steps = 0
        self.log_length = np.zeros(n, dtype=np.int64)
        self.cursor = np.zeros((n, n), dtype=np.int64)  # log entries robot i has sent to j
        self.credit = np.zeros((n, n))
        self._flight: list[tuple[float, int, int, int, np.ndarray, np.ndarray]] = []  # a heap by arrival
        self._sent = 0  # messages sent: keeps the heap's order deterministic
        self.bytes_sent = np.zeros(n, dtype=np.int64)
        self.cells_sent = np.zeros(n, dtype=np.int64)
        self.cells_received = np.zeros(n, dtype=np.int64)  # that were new to the receiver
        self.messages = np.zeros(n, dtype=np.int64)
        self._present = np.zeros(cells, dtype=np.bool_)  # scratch of the prefix search

    def log(self, robot: int) -> np.ndarray:
        """The cells ``robot`` has learned, in order (a read-only view)."""
        out = self._logs[robot][: self.log_length[robot]]
        out.flags.writeable = False
        return out

    def learned(self, robot: int, cells: np.ndarray, t: float, source: int = -1) -> None:
        """Append ``cells`` (flat, newly known to ``robot``'s map) to its log, learned at time
        ``t`` from robot ``source`` (-1: its own scan)."""
        k = len(cells)
        if k == 0:
            return
        n0 = int(self.log_length[robot])
        if n0 + k > len(self._logs[robot]):
            size = max(n0 + k, 2 * len(self._logs[robot]))
            self._logs[robot] = np.resize(self._logs[robot], size)
            self._sources[robot] = np.resize(self._sources[robot], size)
        self._logs[robot][n0: n0 + k] = cells
        self._sources[robot][n0: n0 + k] = source
        self._chunks[robot].append((n0, t))
        self.log_length[robot] = n0 + k

    def _time_of(self, robot: int, entry: int) -> float:
        """When ``robot`` learned its log's ``entry``."""
        chunks = self._chunks[robot]
        return chunks[bisect.bisect_right(chunks, (entry, math.inf)) - 1][1]

    def step(self, t: float, maps: list[Any], links: np.ndarray, active: np.ndarray,
             on_new: Callable[[int, np.ndarray], None]) -> None:
        """One step at time ``t``: deliver the messages due, send over ``links`` (``(k, 2)``
        pairs, both directions) and deliver those already due (no latency). ``maps[i]`` is robot
        ``i``'s map (``known``, an ``int8`` array); ``on_new(i, cells)`` is called with the
        cells a message taught robot ``i`` after they were written into its map."""
        self._deliver(t, maps, active, on_new)
        up = np.zeros((self.n, self.n), dtype=bool)
        if len(links):
            up[links[:, 0], links[:, 1]] = True
            up[links[:, 1], links[:, 0]] = True
        self.credit[~up] = 0.0
        budget = self.rate * self.dt
        for i, j in zip(*np.nonzero(up)):
            i, j = int(i), int(j)
            self.bytes_sent[i] += POSE_BYTES
            credit = self.credit[i, j] + budget - POSE_BYTES
            start, end = int(self.cursor[i, j]), int(self.log_length[i])
            fresh = self._sources[i][start:end] != j  # (not back to where it came from)
            if not fresh.any():
                self.cursor[i, j] = end
                self.credit[i, j] = min(credit, budget)
                continue
            pending = self._logs[i][start:end]
            k, size = self._affordable(pending[fresh], credit)
            if k:
                cells = pending[fresh][:k].astype(np.int64)
                credit -= size
                self.cursor[i, j] = start + (int(np.flatnonzero(fresh)[k - 1]) + 1 if k < fresh.sum() else end - start)
                self.bytes_sent[i] += size
                self.cells_sent[i] += k
                self.messages[i] += 1
                values = maps[i].reshape(-1)[cells]
                heapq.heappush(self._flight, (t + self.latency, self._sent, i, j, cells, values))
                self._sent += 1
            self.credit[i, j] = credit
        self._deliver(t, maps, active, on_new)
        self._ages(t, maps, active)

    def _ages(self, t: float, maps: list[Any], active: np.ndarray) -> None:
        """Add this step's knowledge ages (the module docstring) of every ordered pair of active robots."""
        live = np.flatnonzero(active).tolist()
        for i in live:
            flat = maps[i].reshape(-1)
            for j in live:
                if i == j:
                    continue
                end = int(self.log_length[j])
                k = self._known_to[i, j] = _first_unknown(flat, self._logs[j], int(self._known_to[i, j]), end)
                if k < end:
                    self._age_sum += t - self._time_of(j, k)
        self._pair_steps += len(live) * (len(live) - 1)

    def mean_age(self) -> float | None:
        """The mean age [s] of what a robot knows of a teammate's map, over the steps so far."""
        return self._age_sum / self._pair_steps if self._pair_steps else None

    def _affordable(self, pending: np.ndarray, credit: float) -> tuple[int, int]:
        """The most cells at the head of ``pending`` whose message the ``credit`` pays for, and
        the message's size."""
        if math.isinf(credit):
            return len(pending), message_bytes(pending)
        if credit < HEADER_BYTES + RUN_BYTES + 1:
            return 0, 0
        # a message of k cells has one run at least and 2 bits a cell: no more than this many fit
        hi = min(len(pending), int(4 * (credit - HEADER_BYTES - RUN_BYTES)) + 1)
        k, size = _longest_prefix(pending, hi, credit, self._present)
        if k > MAX_RUN:  # a run split at MAX_RUN costs more than the pass counted
            size = message_bytes(pending[:k])
            while k and size > credit:
                k -= 1
                size = message_bytes(pending[:k])
        return k, size

    def _deliver(self, t: float, maps: list[Any], active: np.ndarray, on_new: Callable[[int, np.ndarray], None]) -> None:
        while self._flight and self._flight[0][0] <= t + 1e-9:
            _, _, i, j, cells, values = heapq.heappop(self._flight)
            if not active[j]:
                continue
            flat = maps[j].reshape(-1)
            new = flat[cells] < 0
            if not new.any():
                continue
            cells, values = cells[new], values[new]
            flat[cells] = values
            self.cells_received[j] += len(cells)
            self.learned(j, cells, t, i)
            on_new(j, cells)
