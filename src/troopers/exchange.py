"""Map sharing over links of limited rate and latency: maps are sent, not merged by magic.

With a finite ``link_rate`` [bytes/s] or a ``link_latency`` > 0 s, every robot keeps its own map
and plans on it. Each robot logs the cells its own scans discover (those new to its map), in
order; what a robot knows of a teammate ``k``'s discoveries is a prefix of ``k``'s log, and its
*holdings* are the lengths of those prefixes, one per robot (a vector clock). Every step, over
each radio link ``i -> j`` that works (range, walls, the radio model, losses:
:meth:`troopers.loop.TeamLoop.links`), robot ``i`` sends its pose and role (:data:`POSE_BYTES`)
and the holdings that changed since the link last carried them (4 bytes each: all of them after
the link was down), then, as many as the link's credit pays for, the discoveries it holds and
``j`` lacks, robot by robot (its own first), each continuing the prefix ``j`` holds or what is
already on its way to ``j``. So maps travel hop by hop through a sub-team and a robot never
sends a cell back to where it came from; ``i`` leaves robot ``k``'s discoveries to ``k`` itself
where ``k`` is linked to ``j`` too. The credit grows by ``link_rate * dt`` each step the link
works and is spent on what is sent (a link with nothing to send keeps one step's worth; a link
that fails loses its credit; a link slower than the poses carries nothing else). A message
arrives ``link_latency`` later (a message that arrives as a step begins is sent on in that
step; with no latency, in the next one); one to a robot lost before it arrives is lost.

A message of ``k`` cells costs :func:`message_bytes`: a header of :data:`HEADER_BYTES`,
:data:`RUN_BYTES` per run of consecutive flat cell indices (a 4-byte first index and a 4-byte
length), and 2 bits per cell for its state (free or occupied).

The *time to merge* after a reconnection: when two robots come into one sub-team again, how long
until each holds every discovery either held as they met (:attr:`MapExchange.merges`).

The *knowledge age* of robot ``i`` about robot ``k`` is the age of the oldest discovery of ``k``
that ``i`` lacks (0 when it holds them all; the age of information);
:meth:`MapExchange.mean_age` averages it over every step and ordered pair of active robots.

Roles and sub-teams still follow the radio at once (poses and roles are small); only the maps
wait for their bytes. The simulator's default, an unlimited rate with no latency, merges the maps
of a sub-team as the paper's robots do, and no bytes are counted. Sending, delivery and the ages
are compiled loops over the links of a step.
"""

from __future__ import annotations

import collections
from typing import Any, Callable

import numpy as np
from numba import njit
from numba.typed import List

__all__ = ["MapExchange", "message_bytes", "HEADER_BYTES", "POSE_BYTES", "RUN_BYTES", "HOLDING_BYTES"]

HEADER_BYTES = 8  # sender, receiver and cell count of a message
POSE_BYTES = 16  # a robot's position, heading and role, every step, on every link
HOLDING_BYTES = 4  # one entry of the holdings, when it changed
RUN_BYTES = 8  # a run of consecutive cells: its first index and its length, 4 bytes each


def message_bytes(cells: np.ndarray) -> int:
    """The encoded size [bytes] of a message of the flat cells ``cells`` (the module docstring).

    >>> message_bytes(np.array([7, 5, 6, 9]))  # runs 5-7 and 9, 4 cells of 2 bits
    25
    """
    k = len(cells)
    if k == 0:
        return 0
    s = np.sort(np.asarray(cells, dtype=np.int64))
    runs = 1 + int(np.count_nonzero(np.diff(s) != 1))
    return HEADER_BYTES + RUN_BYTES * runs + (2 * k + 7) // 8


@njit(cache=True)
def _send(pairs: np.ndarray, up: np.ndarray, logs: np.ndarray, length: np.ndarray, have: np.ndarray,
          sent: np.ndarray, credit: np.ndarray, budget: float, overhead: np.ndarray, present: np.ndarray,
          parts: np.ndarray, bytes_sent: np.ndarray, cells_sent: np.ndarray) -> int:
    """Send over the directed links ``pairs`` (``(k, 2)``, sorted by receiver): each pays its
    overhead (pose and holdings), then the discoveries the receiver lacks, robot by robot, the
    sender's own first, while the credit pays for them (runs counted as cells are added). Part
    ``p`` of the messages is ``parts[p]`` = (sender, receiver, origin, first entry, end entry).
    Returns the parts."""
    n = length.shape[0]
    n_parts = 0
    for p in range(pairs.shape[0]):
        i = pairs[p, 0]
        j = pairs[p, 1]
        bytes_sent[i] += overhead[p]
        c = credit[i, j] + budget - overhead[p]
        first = n_parts
        runs = 0
        k = 0
        size = 0
        full = False
        for o in range(n):
            origin = (i + o) % n  # its own discoveries first
            if full:
                break
            if origin != i and origin != j and up[origin, j]:
                continue  # the origin tells j itself
            start = max(have[j, origin], sent[i, j, origin])
            end = have[i, origin]
            e = start
            while e < end:
                v = logs[origin, e]
                left = v > 0 and present[v - 1]
                right = v + 1 < present.shape[0] and present[v + 1]
                dr = -1 if left and right else (1 if not left and not right else 0)
                cost = HEADER_BYTES + RUN_BYTES * (runs + dr) + (2 * (k + 1) + 7) // 8
                if cost > c:
                    full = True
                    break
                runs += dr
                present[v] = True
                k += 1
                size = cost
                e += 1
            if e > start:
                parts[n_parts, 0] = i
                parts[n_parts, 1] = j
                parts[n_parts, 2] = origin
                parts[n_parts, 3] = start
                parts[n_parts, 4] = e
                n_parts += 1
                sent[i, j, origin] = e
        for q in range(first, n_parts):  # clear the scratch
            for e in range(parts[q, 3], parts[q, 4]):
                present[logs[parts[q, 2], e]] = False
        if k == 0:
            credit[i, j] = min(c, budget)
            continue
        credit[i, j] = c - size
        bytes_sent[i] += size
        cells_sent[i] += k
    return n_parts


@njit(cache=True)
def _deliver(parts: np.ndarray, n_parts: int, logs: np.ndarray, truth: np.ndarray, maps: Any,
             active: np.ndarray, have: np.ndarray, received: np.ndarray, new: np.ndarray, new_of: np.ndarray) -> int:
    """Write the parts ``parts[:n_parts]`` into their receivers' maps (the cells they did not
    know, with their states) and advance the receivers' holdings; the new cells go to ``new``,
    part after part (``new_of[p]`` = the end of part ``p``'s there). Returns how many were new."""
    n_new = 0
    for p in range(n_parts):
        j = parts[p, 1]
        origin = parts[p, 2]
        if active[j]:
            for e in range(parts[p, 3], parts[p, 4]):
                v = logs[origin, e]
                if maps[j][v] < 0:
                    maps[j][v] = truth[v]
                    received[j] += 1
                    new[n_new] = v
                    n_new += 1
            if parts[p, 3] <= have[j, origin] < parts[p, 4]:
                have[j, origin] = parts[p, 4]
        new_of[p] = n_new
    return n_new


@njit(cache=True)
def _ages(live: np.ndarray, have: np.ndarray, length: np.ndarray, times: np.ndarray, t: float) -> float:
    """The sum of this step's knowledge ages over the ordered pairs of ``live`` robots."""
    total = 0.0
    for a in range(live.shape[0]):
        i = live[a]
        for b in range(live.shape[0]):
            k = live[b]
            if i != k and have[i, k] < length[k]:
                total += t - times[k, have[i, k]]
    return total


class MapExchange:
    """The discovery logs, holdings, credits and messages in flight of ``n`` robots' maps (the
    module docstring).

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
    truth
        The ground truth (the states a message carries: the static world's).
    """

    def __init__(self, n: int, rate: float, latency: float, dt: float, truth: np.ndarray):
        self.n = n
        self.rate = float(rate)
        self.latency = float(latency)
        self.dt = float(dt)
        self._truth = truth.reshape(-1)
        self._logs = np.empty((n, 1024), dtype=np.int32 if self._truth.size < 2**31 else np.int64)
        self._times = np.empty((n, 1024), dtype=np.float64)
        self.log_length = np.zeros(n, dtype=np.int64)
        self.have = np.zeros((n, n), dtype=np.int64)  # have[i, k]: the prefix of k's discoveries i holds
        self._told = np.zeros((n, n, n), dtype=np.int64)  # the holdings i last told j (-1: never)
        self._told[:] = -1
        self._sent = np.zeros((n, n, n), dtype=np.int64)  # sent[i, j, k]: k's discoveries i sent j up to
        self.credit = np.zeros((n, n))
        self._flight: collections.deque = collections.deque()  # (arrival, parts) of each step with some
        self._age_sum = 0.0
        self._pair_steps = 0
        self.bytes_sent = np.zeros(n, dtype=np.int64)
        self.cells_sent = np.zeros(n, dtype=np.int64)
        self.cells_received = np.zeros(n, dtype=np.int64)  # that were new to the receiver
        self._present = np.zeros(self._truth.size, dtype=np.bool_)  # scratch of the message sizes
        self._together: np.ndarray | None = None  # the pairs in one sub-team in the last step
        self._merging: dict[tuple[int, int], tuple[float, np.ndarray]] = {}  # met at t, to hold this
        self._maps: list[np.ndarray] = []  # the maps of the last step, and their flat views
        self._flat: Any = None
        self.merges: list[tuple[float, int, int, float]] = []  # (t, i, j, seconds) of each reconnection merged

    def discoveries(self, robot: int) -> np.ndarray:
        """The cells ``robot``'s own scans discovered, in order (a copy)."""
        return self._logs[robot, : self.log_length[robot]].astype(np.int64)

    def learned(self, robot: int, cells: np.ndarray, t: float) -> None:
        """Log ``cells`` (flat), which ``robot``'s scan at time ``t`` discovered (new to its map)."""
        k = len(cells)
        if k == 0:
            return
        n0 = int(self.log_length[robot])
        if n0 + k > self._logs.shape[1]:
            size = max(n0 + k, 2 * self._logs.shape[1])
            for name in ("_logs", "_times"):
                old = getattr(self, name)
                grown = np.empty((self.n, size), dtype=old.dtype)
                grown[:, : old.shape[1]] = old
                setattr(self, name, grown)
        self._logs[robot, n0: n0 + k] = cells
        self._times[robot, n0: n0 + k] = t
        self.log_length[robot] = n0 + k
        self.have[robot, robot] = n0 + k

    def step(self, t: float, maps: list[np.ndarray], links: np.ndarray, labels: np.ndarray,
             on_new: Callable[[int, np.ndarray], None]) -> None:
        """One step at time ``t``: deliver the messages due, send over ``links`` (``(k, 2)``
        pairs, both directions) and deliver those already due (no latency). ``maps[i]`` is robot
        ``i``'s map (``known``, an ``int8`` array); ``labels`` the radio's sub-teams (-1: lost);
        ``on_new(i, cells)`` is called, once per receiver and delivery, with the cells that
        messages taught robot ``i``, after they were written into its map."""
        active = labels >= 0
        self._meetings(t, labels)
        flat = self._flat_maps(maps)
        while self._flight and self._flight[0][0] <= t + 1e-9:
            self._arrive(self._flight.popleft()[1], flat, active, on_new)
        up = np.zeros((self.n, self.n), dtype=bool)
        if len(links):
            up[links[:, 0], links[:, 1]] = True
            up[links[:, 1], links[:, 0]] = True
        self.credit[~up] = 0.0
        self._told[~up] = -1  # a link that failed tells all the holdings again
        receivers, senders = np.nonzero(up.T)  # (sorted by receiver)
        pairs = np.stack([senders, receivers], axis=1).astype(np.int64)
        told = self._told[senders, receivers]  # (k, n)
        overhead = POSE_BYTES + HOLDING_BYTES * (told != self.have[senders]).sum(axis=1)
        self._told[senders, receivers] = self.have[senders]
        parts = np.empty((len(pairs) * self.n, 5), dtype=np.int64)
        n_parts = _send(pairs, up, self._logs, self.log_length, self.have, self._sent, self.credit, self.rate * self.dt,
                        overhead.astype(np.int64), self._present, parts, self.bytes_sent, self.cells_sent)
        if n_parts:
            if self.latency > 0:
                self._flight.append((t + self.latency, parts[:n_parts].copy()))
            else:
                self._arrive(parts[:n_parts], flat, active, on_new)
        self._merged(t, labels)
        live = np.flatnonzero(active)
        self._age_sum += _ages(live, self.have, self.log_length, self._times, t)
        self._pair_steps += len(live) * (len(live) - 1)

    def _flat_maps(self, maps: list[np.ndarray]) -> Any:
        """The maps as the compiled loops take them (a typed list of flat views), made again only
        when a map was replaced (the maps of a run keep their arrays)."""
        if len(self._maps) != len(maps) or any(a is not b for a, b in zip(self._maps, maps)):
            self._maps = list(maps)
            self._flat = List([m.reshape(-1) for m in maps])
        return self._flat

    def _meetings(self, t: float, labels: np.ndarray) -> None:
        """Start the clock of the pairs that came into one sub-team."""
        together = (labels[:, None] == labels[None, :]) & (labels >= 0)[:, None]
        if self._together is not None:
            for i, j in zip(*np.nonzero(np.triu(together & ~self._together, 1))):
                self._merging[int(i), int(j)] = (t, np.maximum(self.have[i], self.have[j]))
        self._together = together

    def _merged(self, t: float, labels: np.ndarray) -> None:
        """Stop the clock of the pairs that now hold what either held as they met."""
        for (i, j), (met, target) in list(self._merging.items()):
            if labels[i] < 0 or labels[j] < 0:
                del self._merging[i, j]
            elif (self.have[i] >= target).all() and (self.have[j] >= target).all():
                self.merges.append((t, i, j, t - met))
                del self._merging[i, j]

    def _arrive(self, parts: np.ndarray, flat: Any, active: np.ndarray, on_new: Callable[[int, np.ndarray], None]) -> None:
        size = int(np.sum(parts[:, 4] - parts[:, 3]))
        new = np.empty(size, dtype=np.int64)
        new_of = np.empty(len(parts), dtype=np.int64)
        _deliver(parts, len(parts), self._logs, self._truth, flat, active, self.have, self.cells_received, new, new_of)
        start = 0
        for p in range(len(parts)):  # (parts to one receiver are adjacent: one call for each)
            if p + 1 < len(parts) and parts[p + 1, 1] == parts[p, 1]:
                continue
            if new_of[p] > start:
                on_new(int(parts[p, 1]), new[start: new_of[p]])
            start = int(new_of[p])

    def mean_age(self) -> float | None:
        """The mean age [s] of what a robot holds of a teammate's discoveries, over the steps so far."""
        return self._age_sum / self._pair_steps if self._pair_steps else None
