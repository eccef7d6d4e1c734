"""Fixed runs give the results recorded in ``benchmarks/fingerprints.json`` (summaries and
trajectory hashes of planar and 3-D scenarios: every strategy, sub-teams, losses, cones, unicycles,
a city), so a refactor that must not change results is checked at each step. Numba compiles for
the host CPU: on another CPU than the recorded one the comparison is skipped, saying so."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # the fast tier (pytest -m "not slow") leaves these out: CONTRIBUTING.md

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "fingerprints.py"


def _module():
    spec = importlib.util.spec_from_file_location("fingerprints", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_fixed_runs_give_the_recorded_fingerprints():
    fp = _module()
    recorded = json.loads(fp.FILE.read_text())
    if recorded["cpu"] != fp.host_cpu():
        pytest.skip(f"fingerprints recorded on {recorded['cpu']}, this CPU is {fp.host_cpu()}")
    assert sorted(recorded["runs"]) == sorted(fp.SCENES)
    for label, changes in fp.SCENES.items():
        assert fp.fingerprint(changes) == recorded["runs"][label], label
