"""The checked boundary between a strategy and the simulator.

A strategy (a built-in one, a plugin, an RL agent's driver) hands the simulator an action every
step; compiled kernels then read its arrays by index. Every action is checked here first: its
type, the shapes and dtypes of its arrays, finite values, robot ids; the way points, once in
cells, are checked to lie inside the map (:meth:`troopers.loop.TeamLoop._set_paths`). A
strategy's own exception, or an action that fails a check, becomes one
:class:`~troopers.errors.StrategyError` naming the strategy, its file and the step. Interrupts
(Ctrl-C, SIGTERM, also as compiled code wraps them) pass through unchanged.
"""

from __future__ import annotations

import inspect
import math
import numbers
from typing import Any, Callable

import numpy as np

from .errors import StrategyError, TroopersError, cut, cut_text, interruption_behind
from .protocol import Action

__all__ = ["strategy_label", "ask_strategy", "check_action"]


def strategy_label(strategy: Any) -> str:
    """``strategy 'NAME' (FILE)``: how messages name a strategy."""
    name = getattr(strategy, "name", None) or type(strategy).__name__
    try:
        file = inspect.getsourcefile(type(strategy)) or inspect.getfile(type(strategy))
    except (TypeError, OSError):
        file = type(strategy).__module__
    return f"strategy {str(name)!r} ({file})"


def ask_strategy(strategy: Any, call: Callable[[], Any], where: Callable[[], str]) -> Any:
    """``call()`` (the strategy's ``act`` or ``reset``), its own exception reported as a
    :class:`StrategyError` at ``where()`` (a project error it raised is passed on as it is)."""
    try:
        return call()
    except TroopersError:
        raise
    except Exception as exc:
        if interruption_behind(exc) is not None:
            raise
        raise StrategyError(f"{strategy_label(strategy)} raised {type(exc).__name__} at {where()}: "
                            f"{cut_text(str(exc), 200)}") from exc


def check_action(action: Any, strategy: Any, n: int, dims: int, where: Callable[[], str]) -> None:
    """Raise :class:`StrategyError` unless ``action`` is a well-formed :class:`troopers.Action` for
    ``n`` robots in ``dims`` dimensions (``face_yaw`` and ``face_pitch`` only in 3-D)."""

    def fail(problem: str) -> None:
        raise StrategyError(f"{strategy_label(strategy)} at {where()}: {problem}")

    if not isinstance(action, Action):
        fail(f"returned {cut(action)}, not a {Action.__name__}")
    _mask(action.follow, "follow", n, fail, required=True)
    _mask(action.idle, "idle", n, fail)
    _mask(getattr(action, "hover", None), "hover", n, fail)
    force = action.force
    if force is not None:
        if not (isinstance(force, np.ndarray) and force.shape == (n, dims) and force.dtype.kind in "fiu"):
            fail(f"force must be a float array of shape ({n}, {dims}) [m/s^2] or None, got {_describe(force)}")
        if not math.isfinite(force.sum()) and not np.isfinite(force).all():  # (the sum: the quick test)
            bad = int(np.flatnonzero(~np.isfinite(force).all(axis=1))[0])
            fail(f"force holds a NaN or an infinite value (robot {bad})")
    roles = action.roles
    if roles is not None:
        if not (isinstance(roles, np.ndarray) and roles.shape == (n,) and roles.dtype.kind in "iub"):
            fail(f"roles must be an integer array of shape ({n},) or None, got {_describe(roles)}")
        if roles.dtype.kind != "b" and np.count_nonzero(roles.view(f"u{roles.itemsize}") > 1):  # (negatives too)
            fail(f"roles must be 0 (trooper) or 1 (leader), got {cut(np.unique(roles).tolist())}")
    for name in ("face_yaw", "face_pitch"):
        angles = getattr(action, name, None)
        if angles is not None:
            if dims != 3:
                fail(f"{name} steers a MAV's sensor in 3-D; in the plane the heading follows the motion (leave it None)")
            if not (isinstance(angles, np.ndarray) and angles.shape == (n,) and angles.dtype.kind == "f"):
                fail(f"{name} must be a float array of shape ({n},) [rad] or None, got {_describe(angles)}")
            if np.isinf(angles).any():
                fail(f"{name} holds an infinite value (NaN means: the direction of flight)")
    if not (isinstance(action.damping, numbers.Real) and math.isfinite(action.damping)):
        fail(f"damping must be a finite number [1/s], got {cut(action.damping)}")
    if not isinstance(action.guarded, (bool, np.bool_)):
        fail(f"guarded must be True or False, got {cut(action.guarded)}")
    paths = action.paths
    if not isinstance(paths, dict):
        fail(f"paths must be a dict of robot -> way points, got {_describe(paths)}")
    for robot, path in paths.items():
        if type(robot) is not int and (isinstance(robot, (bool, np.bool_)) or not isinstance(robot, numbers.Integral)) \
                or not 0 <= int(robot) < n:
            fail(f"paths names robot {cut(robot)}; the robots are 0-{n - 1}")
        if type(path).__name__ == "Route":  # the planner service's own: checked in cells by the loop
            continue
        if not (isinstance(path, np.ndarray) and path.ndim == 2 and path.shape[1] == dims and path.dtype.kind in "fiu"):
            fail(f"the path of robot {robot} must be a Route or a float array of shape (k, {dims}), "
                 f"got {_describe(path)}")


def _mask(value: Any, name: str, n: int, fail: Callable[[str], None], required: bool = False) -> None:
    if value is None and not required:
        return
    if not (isinstance(value, np.ndarray) and value.dtype == np.bool_ and value.shape == (n,)):
        fail(f"{name} must be a bool array of shape ({n},){'' if required else ' or None'}, got {_describe(value)}")


def _describe(value: Any) -> str:
    if isinstance(value, np.ndarray):
        return f"an array of shape {value.shape} and dtype {value.dtype}"
    return f"{type(value).__name__} {cut(value, 40)}"
