"""What a run folder's ``manifest.json`` records of a run: its scenario as JSON values, its seed,
the software versions and the command line (read back by
:func:`troopers.scenario.read_manifest`). Imports no simulator, so that writing a result's files
needs only the result."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .scenario import Scenario

__all__ = ["scenario_to_dict", "run_manifest"]


def scenario_to_dict(scenario: "Scenario") -> dict[str, Any]:
    """The scenario as JSON values: tuples as lists, infinities as ``"inf"``, a map file as an
    absolute path (so that the record still works from another folder).
    :func:`troopers.scenario.scenario_from_dict` reads it back.

    >>> from troopers import Scenario
    >>> from troopers.scenario import scenario_from_dict
    >>> d = scenario_to_dict(Scenario(map="cup", comm_range=float("inf"), losses=((1, 20.0),)))
    >>> d["map"], d["comm_range"], d["losses"]
    ('cup', 'inf', [[1, 20.0]])
    >>> scenario_from_dict(d, "example") == Scenario(map="cup", losses=((1, 20.0),))
    True
    """
    def plain(v: Any) -> Any:
        if isinstance(v, float) and not math.isfinite(v):
            return str(v)
        if isinstance(v, tuple):
            return [plain(x) for x in v]
        return v

    data = {f.name: plain(getattr(scenario, f.name)) for f in dataclasses.fields(scenario)}
    path = Path(scenario.map)
    if path.suffix and path.is_file():
        data["map"] = str(path.resolve())
    data["plugins"] = [str(Path(p).resolve()) if Path(p).is_file() else p for p in scenario.plugins]
    return data


def run_manifest(scenario: "Scenario") -> dict[str, Any]:
    """What it takes to reproduce a run of ``scenario`` (``manifest.json``): the resolved
    scenario, its seed, the software versions and the command line."""
    import platform
    import sys
    from importlib import metadata

    versions = {}
    for pkg in ("troopers", "numpy", "numba", "scipy", "pyyaml", "pillow", "typer", "rich", "matplotlib"):
        try:
            versions[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            versions[pkg] = None
    return {"scenario": scenario_to_dict(scenario), "seed": scenario.seed, "python": platform.python_version(),
            "platform": platform.platform(), "versions": versions, "command": sys.argv}
