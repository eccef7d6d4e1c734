"""Shared fixtures: random maps, the location of the real maps in ../shared/maps, and the
hypothesis profiles.

Hypothesis runs with the ``ci`` profile unless ``HYPOTHESIS_PROFILE`` names another (or
``--hypothesis-profile`` is given): ``ci`` is derandomized, so ``python -m pytest`` tries the
same examples on every run; ``dev`` draws fresh random examples (and keeps failures in the local
example database) to look for new failures: ``HYPOTHESIS_PROFILE=dev python -m pytest ...``.

The real-map tests skip when ../shared/maps is missing, except where the maps are required: when
``CI`` is set (to anything but ``""``, ``0`` or ``false``) or ``TROOPERS_REQUIRE_SHARED_MAPS=1``;
there they fail (:func:`shared_maps_missing`). In the same places every package of the ``test``
extra must be importable: a test that would skip for want of one fails the session at its start
instead (:func:`pytest_sessionstart`; ``TROOPERS_REQUIRE_EXTRAS=1`` asks for it elsewhere).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

SHARED_MAPS = Path(__file__).resolve().parents[1].parent / "shared" / "maps"

settings.register_profile(
    "ci",
    derandomize=True,  # implies database=None: no example replayed from an earlier run
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],  # a timing check would make the run machine-dependent
)
settings.register_profile("dev", derandomize=False, deadline=None, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE") or "ci")


def _env_flag(name: str) -> bool:
    return os.environ.get(name, "").strip().lower() not in ("", "0", "false", "no")


def shared_maps_required() -> bool:
    """True where a missing ../shared/maps is an error: ``CI`` or ``TROOPERS_REQUIRE_SHARED_MAPS`` set."""
    return _env_flag("CI") or _env_flag("TROOPERS_REQUIRE_SHARED_MAPS")


def shared_maps_missing(what: Path) -> None:
    """End the current test because ``what`` (the real maps or one of their files) is missing:
    a failure where the maps are required (:func:`shared_maps_required`), a skip otherwise."""
    message = f"real maps not found: {what} is missing (the project expects the maps in {SHARED_MAPS})"
    if shared_maps_required():
        pytest.fail(message + "; CI or TROOPERS_REQUIRE_SHARED_MAPS=1 requires them", pytrace=False)
    pytest.skip(message)


#: Modules of the ``test`` extra that tests import (or skip without).
TEST_EXTRA_MODULES = ("matplotlib", "imageio", "imageio_ffmpeg", "pandas", "pyarrow", "distributed", "gymnasium",
                      "pettingzoo", "mcap", "mcap_ros2", "rerun", "optuna", "playwright")


def pytest_sessionstart(session: pytest.Session) -> None:
    """Where CI runs (or ``TROOPERS_REQUIRE_EXTRAS`` is set), stop at once when a package of the
    test extra is missing, rather than let its tests skip unseen."""
    if not (shared_maps_required() or _env_flag("TROOPERS_REQUIRE_EXTRAS")):
        return
    from importlib.util import find_spec

    missing = [m for m in TEST_EXTRA_MODULES if find_spec(m) is None]
    if missing:
        pytest.exit(f"the test extra is not fully installed (missing: {', '.join(missing)}); "
                    "pip install -e '.[viz,test]'", returncode=1)


def random_truth(rng: np.random.Generator, h: int, w: int, density: float) -> np.ndarray:
    """An ``int8`` truth (0 free, 1 occupied) with random blocks and a frame."""
    occ = rng.random((h, w)) < density
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    return occ.astype(np.int8)


@pytest.fixture
def shared_maps() -> Path:
    if not SHARED_MAPS.is_dir():
        shared_maps_missing(SHARED_MAPS)
    return SHARED_MAPS


def field_force(known: np.ndarray, pos, troopers, res: float, params, frontier=None, band=None, active=None,
                sight=None) -> np.ndarray:
    """The field force (``(n, d)``) of :func:`troopers.fields.trooper_forces` on ``troopers`` at the
    cell positions ``pos`` over the map ``known`` whose frontier is exactly the flat cells
    ``frontier`` (default: its frontier by :func:`troopers.belief.frontier_mask`)."""
    from troopers.belief import BeliefMap, frontier_mask
    from troopers.bitmap import set_bits
    from troopers.fields import trooper_forces
    from troopers.segment import as_layers

    b = BeliefMap(known.shape, band)
    b.known[...] = known
    fr = np.flatnonzero(frontier_mask(known, b.band)) if frontier is None else np.asarray(frontier, np.int64)
    set_bits(b.frontier_bits, fr)
    b._fr_list[: len(fr)] = fr
    index = np.unravel_index(fr, known.shape)
    index = index if known.ndim == 3 else (np.zeros_like(fr),) + index
    np.add.at(b._counts, tuple(i // 8 for i in index), 1)
    b._n_list = b.n_frontier = len(fr)
    pos = np.asarray(pos, float)
    out = np.zeros(pos.shape)
    occ, layers = as_layers(b.known)
    active = np.ones(len(pos), bool) if active is None else np.asarray(active)
    trooper_forces(occ, *b.band, layers, *b.frontier_set, pos, active, np.asarray(troopers, np.int64), res,
                   params.k_att, params.k_rep_rob, params.rho0_rob, params.k_rep_obs, params.rho0_obs, params.f_max,
                   params.f_att_max, np.zeros((0, 0), bool) if sight is None else np.asarray(sight),
                   sight is not None, out)
    return out
