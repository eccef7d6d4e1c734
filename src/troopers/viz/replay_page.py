"""An interactive replay page of a run, planar or 3-D: one self-contained HTML file drawn on a canvas.

:func:`write_replay_page` writes ``replay.html`` from a :class:`~troopers.metrics.Result` and its
:class:`~troopers.snapshots.Snapshots`; :func:`replay_page_for_run` re-simulates a run folder
first (:func:`~troopers.snapshots.replay_run`, which checks the replay against ``summary.json``).
The page needs no network access: the player (``replay_template.html``, package data) and the
run's data are in the one file. It has play / pause, a time scrubber, a speed, step forward and
back, toggles for the layers (ground truth, explored, frontier, sensor discs, trajectories,
communication links and sub-teams, leaders' targets and paths), a robot list to highlight or
follow one robot, a coverage chart that moves with the scrubber, and a tooltip with a robot's id,
role and sub-team. The colours are those of the figures and animations
(:data:`~troopers.viz.style.MAP_COLOURS`, :data:`~troopers.viz.style.ROBOT_COLOURS`).

The data are embedded compactly, each array zlib-compressed and base64-encoded (the page
inflates them with the browser's ``DecompressionStream``):

* the ground truth once, one bit per cell, cropped to the part of the map the run saw
  (:func:`~troopers.viz.animate.view_window`);
* the team's map (the union of the sub-teams' maps) as its deltas: every cell becomes known
  once (knowledge only grows), so each cell stores the frame at which it became known and its
  value (``uint16``: 0 never, else ``2 (frame + 1) + value``); the page sorts the cells by frame
  once and then applies or undoes one frame's delta at a time;
* the frontier is not stored: the page computes it from the known map as
  :func:`~troopers.belief.frontier_mask` does (a known free cell with an unknown 8-neighbour, a
  diagonal one not sealed by two obstacles);
* positions at most every few steps (always at every frame) as ``uint16`` multiples of a
  quantum (1 cm on maps up to 655 m), stored as differences along each robot's series; roles
  with them; sub-teams and the explored fraction (``float64``, exactly the run's coverage series)
  per frame; the planned paths of the robots that follow one, per frame, quantized like the
  positions; the events as JSON.

Communication links are the run's own record of each frame's working links
(:meth:`troopers.loop.TeamLoop.links`: range, walls, the radio model, random loss), kept by the
frames' recorder; with an unlimited range no links are drawn.

A 3-D run's page (:func:`replay_payload` of its :class:`~troopers.viz.space.SpaceFrames`) is the
same player over a top view: blocks of columns, a block an obstacle where a building rises into
the flight band and known from the frame at which :data:`EXPLORED_SHARE` of its flyable voxels
are known; the buildings' heights (``uint8`` of the scene's top) shade the obstacles and draw a
side view's roofs; the MAVs' altitudes (``uint16`` multiples of ``meta.alt_quantum``) place them in
the side view; their headings (``uint16`` of a turn, also a planar cone run's) draw the cones.

The page exposes a small test hook, ``window.replay``, documented at the top of the template.
"""

from __future__ import annotations

import base64
import json
import math
import zlib
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from ..metrics import Result
    from ..snapshots import Snapshots

__all__ = ["write_replay_page", "replay_page_for_run", "replay_payload", "render_page", "REPLAY_FRAMES",
           "SPACE_REPLAY_FRAMES"]

#: Frames a replay page holds at most (animations hold 150).
REPLAY_FRAMES = 2000
#: Frames a 3-D run's replay page holds at most (each frame keeps an image of the top view).
SPACE_REPLAY_FRAMES = 400
#: Position samples per robot at most (every frame's step is always one of them).
POSITION_SAMPLES = 8000
#: Map cells of the drawn image at most: larger maps are drawn in blocks of cells, each block
#: showing its most important layer (as :func:`~troopers.viz.figures.block_classes` does).
IMAGE_CELLS = 1_600_000
FORMAT = 1  # version of the embedded data

def _blob(array: np.ndarray) -> str:
    """``array`` (little-endian) zlib-compressed and base64-encoded."""
    a = np.ascontiguousarray(array)
    if a.dtype.byteorder == ">":
        a = a.byteswap().view(a.dtype.newbyteorder("<"))
    return base64.b64encode(zlib.compress(a.tobytes(), 9)).decode("ascii")


def _plain(value: Any) -> Any:
    """A numpy scalar as a Python number (for JSON), anything else as its text."""
    return value.item() if hasattr(value, "item") else str(value)


def _block_factor(h: int, w: int) -> int:
    """Cells per image pixel a side: 1 up to :data:`IMAGE_CELLS` cells, else the least that fits.

    >>> _block_factor(200, 200), _block_factor(2354, 3912)
    (1, 3)
    """
    return max(1, math.ceil(math.sqrt(h * w / IMAGE_CELLS)))


def _sample_steps(steps: int, frame_steps: np.ndarray, cap: int = POSITION_SAMPLES) -> np.ndarray:
    """Steps whose positions the page stores: every ``k``-th step (at most ``cap``) and every frame's.

    >>> _sample_steps(10, np.array([0, 5, 10]), cap=4).tolist()
    [0, 3, 5, 6, 9, 10]
    """
    k = max(1, math.ceil((steps + 1) / cap))
    return np.union1d(np.arange(0, steps + 1, k), frame_steps).astype(np.int64)


def _planar_map(result: "Result", snapshots: "Snapshots") -> dict[str, Any]:
    """The top-view part of a planar run's payload: the window the run saw, its ground truth
    (bits) and the frame each cell became known at (``uint16``: 0 never, else ``2 (frame + 1) + value``)."""
    from .animate import view_window

    g = result.grid
    h_all, w_all = g.shape
    r0, r1, c0, c1 = view_window(result)
    code_all = np.zeros(h_all * w_all, dtype=np.uint16)
    for f, (cells, values) in enumerate(zip(snapshots.cells, snapshots.values)):
        cells = np.asarray(cells, dtype=np.int64)
        fresh = code_all[cells] == 0
        code_all[cells[fresh]] = 2 * (f + 1) + (np.asarray(values)[fresh] > 0)
    return {"occupied": g.occupied[r0:r1, c0:c1], "code": code_all.reshape(h_all, w_all)[r0:r1, c0:c1],
            "origin": (g.origin[0] + c0 * g.resolution, g.origin[1] + r0 * g.resolution), "resolution": g.resolution,
            "window": [int(r0), int(r1), int(c0), int(c1)], "map_shape": [int(h_all), int(w_all)],
            "factor": _block_factor(r1 - r0, c1 - c0), "blobs": {}, "meta": {"dimension": 2}}


#: A column of a 3-D run counts as explored in the page's top view once this share of its flyable
#: voxels is known (the frames hold the share as 0-255).
EXPLORED_SHARE = 128


def _space_map(result: "Result", frames: Any) -> dict[str, Any]:
    """The top-view part of a 3-D run's payload, from its :class:`~troopers.viz.space.SpaceFrames`:
    blocks of ``frames.factor`` columns; a block is an obstacle where a building rises into the
    flight band, and known from the first frame at which :data:`EXPLORED_SHARE` of its flyable
    voxels are known (a block with none, a building through the ceiling, from the first frame)."""
    from .space import _block_reduce

    world = frames.world
    heights = _block_reduce(world.heights(), frames.factor, "max")  # metres
    occupied = heights > world.floor + 1e-9
    code = np.zeros(heights.shape, dtype=np.uint16)
    for f, share in enumerate(frames.known):
        fresh = (code == 0) & (share >= EXPLORED_SHARE)
        code[fresh] = 2 * (f + 1) + occupied[fresh]
    top = max(world.top, 1e-9)
    edge = frames.factor * world.resolution
    fov = result.summary.get("sensor_fov_deg") or [360.0, 180.0]
    return {"occupied": occupied, "code": code, "origin": (0.0, 0.0), "resolution": edge,
            "window": [0, int(heights.shape[0]), 0, int(heights.shape[1])], "map_shape": list(heights.shape),
            "factor": 1,
            "blobs": {"heights": np.rint(255 * np.clip(heights / top, 0, 1)).astype(np.uint8)},  # of the top
            "meta": {"dimension": 3, "top": world.top,
                     "band": [world.floor, world.top if world.ceiling is None else world.ceiling],
                     "fov_deg": [float(v) for v in fov]}}


def replay_payload(result: "Result", frames: Any) -> dict[str, Any]:
    """The data a replay page embeds (JSON-ready: metadata and base64 blobs): of a planar run
    with its :class:`~troopers.snapshots.Snapshots`, or of a 3-D run with its
    :class:`~troopers.viz.space.SpaceFrames` (a top view with the buildings' heights, the MAVs'
    cones and altitudes for the side view)."""
    from .style import MAP_COLOURS, ROBOT_COLOURS

    space = result.trajectories.shape[2] == 3
    top_view = _space_map(result, frames) if space else _planar_map(result, frames)
    s = result.summary
    occupied, code = top_view["occupied"], top_view["code"]
    h, w = code.shape
    n_frames = len(frames)
    if n_frames < 1:
        raise ValueError("a replay page needs at least one frame")
    if n_frames >= 32767:
        raise ValueError(f"a replay page holds fewer than 32767 frames, got {n_frames}")
    n_steps = len(result.t) - 1
    frame_steps = np.minimum(np.asarray(frames.steps, dtype=np.int64), n_steps)
    truth = np.packbits(np.ascontiguousarray(occupied).ravel(), bitorder="little")

    # positions: uint16 multiples of a quantum, from the window's lower-left corner
    x0, y0 = top_view["origin"]
    res = top_view["resolution"]
    extent = max(w, h) * res
    quantum = max(0.01, extent / 65000.0)
    samples = _sample_steps(n_steps, frame_steps)
    traj = result.trajectories[samples]  # (S, n, d)
    n = traj.shape[1]
    q = np.rint((traj[..., :2] - np.array([x0, y0])) / quantum)
    q = np.clip(q, 0, 65535).astype(np.int64)
    q = np.transpose(q, (1, 2, 0))  # (n, 2, S): each robot's x series, then its y series
    dq = np.diff(q, axis=2, prepend=0).astype(np.uint16)  # wraps; the page sums modulo 2^16
    roles = np.ascontiguousarray(result.roles[samples].T, dtype=np.uint8)  # (n, S)
    frame_sample = np.searchsorted(samples, frame_steps).astype(np.uint32)
    extra = dict(top_view["blobs"])
    meta_extra = dict(top_view["meta"])
    spec = str(s.get("sensor") or "omni")
    if not space and spec.startswith("cone:"):
        meta_extra["fov_deg"] = [float(spec.split(":")[1].split("x")[0]), 0.0]
    yaw = getattr(result, "yaw", None)
    if yaw is not None and meta_extra.get("fov_deg", [360.0])[0] < 360.0:  # cones: their headings
        turn = np.rint(np.mod(yaw[samples].T, 2 * math.pi) / (2 * math.pi) * 65536).astype(np.int64) % 65536
        extra["yaw"] = np.ascontiguousarray(turn, dtype=np.uint16)  # (n, S)
    if space:
        alt_q = max(1e-3, meta_extra["top"] / 65000.0)
        meta_extra["alt_quantum"] = alt_q
        extra["alt"] = np.ascontiguousarray(np.clip(np.rint(traj[..., 2].T / alt_q), 0, 65535), dtype=np.uint16)

    teams = getattr(result, "teams", None)
    if teams is None:
        teams = np.zeros_like(result.roles)
    ft = np.asarray(teams)[frame_steps]
    ft = np.where(ft < 0, 65535, ft).astype(np.uint16)  # (F, n); 65535: lost

    # planned paths per frame: robot ids, point counts, points
    paths = getattr(frames, "paths", None) or [{}] * n_frames
    path_frame = np.zeros(n_frames + 1, dtype=np.uint32)
    path_robot, path_len, points = [], [], []
    for f, planned in enumerate(paths):
        for i, p in sorted(planned.items()):
            p = np.asarray(p, dtype=np.float64)[:, :2]  # (a 3-D path: its top view)
            if not len(p):
                continue
            path_robot.append(i)
            path_len.append(len(p))
            points.append(p)
        path_frame[f + 1] = len(path_robot)
    pts = np.concatenate(points) if points else np.zeros((0, 2))
    pts_q = np.clip(np.rint((pts - np.array([x0, y0])) / quantum), 0, 65535).astype(np.uint16)

    recorded = getattr(frames, "links", None)  # the run's own record of each frame's radio links
    if recorded is not None and len(recorded) == n_frames:
        counts = np.array([len(np.asarray(k).reshape(-1, 2)) for k in recorded], dtype=np.int64)
        extra["link_frame"] = np.concatenate([[0], np.cumsum(counts)]).astype(np.uint32)
        extra["link_pairs"] = (np.concatenate([np.asarray(k, dtype=np.int64).reshape(-1, 2) for k in recorded])
                               if counts.sum() else np.zeros((0, 2), dtype=np.int64)).astype(np.uint16)
    events = [{k: (round(v, 4) if isinstance(v, float) else v) for k, v in e.items()} for e in result.events]
    meta = {
        "format": FORMAT,
        "map": s.get("map"), "strategy": s.get("strategy"), "seed": s.get("seed"),
        "robots": int(n), "sensor_range": s.get("sensor_range"), "comm_range": s.get("comm_range"),
        "dt": s.get("dt"), "t_max": s.get("t_max"), "termination": s.get("termination"),
        "steps": int(n_steps), "sim_time": s.get("sim_time"), "explored_fraction": s.get("explored_fraction"),
        "t_complete": s.get("t_complete"),
        "resolution": res, "origin": [x0, y0], "height": int(h), "width": int(w),
        "window": top_view["window"], "map_shape": top_view["map_shape"],
        "factor": top_view["factor"], "quantum": quantum, "frames": n_frames, "samples": int(len(samples)),
        "paths": int(len(path_robot)),
        "colours": {k: "#%02x%02x%02x" % tuple(round(255 * c) for c in v) for k, v in MAP_COLOURS.items()},
        "robot_colours": list(ROBOT_COLOURS),
        "link_colour": "#333333",
        **meta_extra,
    }
    return {
        "meta": meta,
        "blobs": {
            "events": _blob(np.frombuffer(json.dumps(events, separators=(",", ":"), default=_plain).encode("utf-8"), np.uint8)),
            "truth": _blob(truth),                                   # uint8, bits of the window
            "known": _blob(code.astype("<u2")),                      # uint16 per cell
            "frame_step": _blob(frame_steps.astype("<u4")),          # uint32 per frame
            "frame_t": _blob(np.asarray(result.t, dtype="<f8")[frame_steps]),
            "frame_explored": _blob(np.asarray(result.explored, dtype="<f8")[frame_steps]),
            "frame_sample": _blob(frame_sample.astype("<u4")),
            "frame_team": _blob(ft.astype("<u2")),                   # (F, n)
            "pos": _blob(dq.astype("<u2")),                          # (n, 2, S) differences
            "roles": _blob(roles),                                   # (n, S)
            "path_frame": _blob(path_frame.astype("<u4")),
            "path_robot": _blob(np.asarray(path_robot, dtype="<u2")),
            "path_len": _blob(np.asarray(path_len, dtype="<u4")),
            "path_points": _blob(pts_q.astype("<u2")),               # (P, 2)
            # optional: "yaw" (n, S) uint16 of a turn; in 3-D "heights" uint8 per cell (of meta.top) and
            # "alt" (n, S) uint16 multiples of meta.alt_quantum; the recorded links: "link_frame"
            # (F + 1) uint32 offsets into "link_pairs" (L, 2) uint16
            **{k: _blob(v.astype(v.dtype.newbyteorder("<"))) for k, v in extra.items()},
        },
    }


def render_page(payload: dict[str, Any], title: str | None = None) -> str:
    """The HTML of a replay page holding ``payload`` (:func:`replay_payload`)."""
    import html

    template = resources.files("troopers.viz").joinpath("replay_template.html").read_text(encoding="utf-8")
    data = json.dumps(payload, separators=(",", ":"), allow_nan=False).replace("<", "\\u003c")
    meta = payload["meta"]
    title = title or f"troopers replay: {meta['strategy']} on {meta['map']}, {meta['robots']} robots"
    return template.replace("__REPLAY_TITLE__", html.escape(title)).replace('"__REPLAY_DATA__"', data, 1)


def write_replay_page(result: "Result", snapshots: Any, path: str | Path, title: str | None = None) -> Path:
    """Write the replay page of ``result`` with the frames of ``snapshots`` (a planar run's
    :class:`~troopers.snapshots.Snapshots`, a 3-D run's :class:`~troopers.viz.space.SpaceFrames`)
    to ``path`` (atomically).

    Examples
    --------
    >>> import tempfile
    >>> from troopers import Scenario
    >>> from troopers.scenario import build_simulation
    >>> from troopers.snapshots import Recorder
    >>> rec = Recorder(max_frames=20)
    >>> result = build_simulation(Scenario(map="open", robots=2, t_max=5.0)).run(seed=0, on_step=rec)
    >>> page = write_replay_page(result, rec.finish(result), Path(tempfile.mkdtemp()) / "replay.html")
    >>> text = page.read_text(encoding="utf-8")
    >>> "window.replay" in text and "http://" not in text and "https://" not in text
    True
    """
    from .._files import atomic_write_text

    path = Path(path)
    atomic_write_text(path, render_page(replay_payload(result, snapshots), title))
    return path


def replay_page_for_run(run_dir: str | Path, path: str | Path | None = None, max_frames: int | None = None) -> Path:
    """Re-simulate the run in ``run_dir`` (checked against its ``summary.json``) and write its
    replay page to ``path`` (default ``run_dir/replay.html``), with at most ``max_frames`` frames
    (default :data:`REPLAY_FRAMES`, a 3-D run's :data:`SPACE_REPLAY_FRAMES`).

    Raises :class:`~troopers.errors.ReplayError` when the folder is not a run folder or the replay
    differs from the recorded run.
    """
    from ..snapshots import replay_run, run_folder_summary

    run_dir = Path(run_dir)
    if run_folder_summary(run_dir)[1].get("dimension") == 3:
        from .space import replay_space_run

        result, frames = replay_space_run(run_dir, max_frames=max_frames or SPACE_REPLAY_FRAMES)
    else:
        result, frames = replay_run(run_dir, max_frames=max_frames or REPLAY_FRAMES)
    return write_replay_page(result, frames, run_dir / "replay.html" if path is None else path)
