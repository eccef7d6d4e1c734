"""Fuzzing every input a user hands over: map files (random bytes, random YAML documents),
scenario, sweep and study tables, voxel files, run manifests, a strategy's actions and the RL
environment's settings. Nothing may raise but a TroopersError; a strategy's action is checked
at the step, and its runs are identical run to run.

Derandomized, with few examples, so that the suite stays seconds long and repeatable;
``TROOPERS_FUZZ_EXAMPLES=N`` asks for N examples a test with a random seed each session
(``benchmarks/fuzz_long.py`` runs it for minutes).
"""

from __future__ import annotations

import io
import json
import math
import os
import tomllib
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import troopers
from troopers.errors import StrategyError, TroopersError
from troopers.maps import load_map
from troopers.scenario import parse_scenario
from troopers.schema import SETTINGS, TABLES

pytestmark = pytest.mark.slow  # the fast tier (pytest -m "not slow") leaves these out: CONTRIBUTING.md

ROOT = Path(__file__).resolve().parents[1]
SCALARS = st.one_of(st.none(), st.booleans(), st.integers(-10**12, 10**12),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12))
DOCUMENTS = st.recursive(SCALARS, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=8), inner, max_size=4)), max_leaves=12)
# the keys of a scenario file, from the one declaration of the settings, and a few the strategy and no one knows
SCENARIO_KEYS = {table: [*keys, *([t for t in TABLES if t] + ["x"] if table == "" else [])]
                 for table, keys in TABLES.items()}
SCENARIO_KEYS["strategy"] += ["r_lead", "k_att", "beta"]
MAP_KEYS = ["image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh", "mode"]
_LONG = int(os.environ.get("TROOPERS_FUZZ_EXAMPLES", "0"))


def fuzz(examples: int):
    """Settings for a fuzz test: ``examples`` derandomized examples, or the long run's number."""
    return settings(max_examples=_LONG or examples, derandomize=not _LONG, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


FUZZ = fuzz(150)


def accepts_or_refuses(load, *args) -> None:
    try:
        load(*args)
    except TroopersError:
        pass


@FUZZ
@given(st.binary(max_size=300), st.sampled_from([".yaml", ".png", ".pgm"]))
def test_random_bytes_as_a_map_file(tmp_path_factory, data, suffix):
    path = tmp_path_factory.mktemp("fuzz") / f"map{suffix}"
    path.write_bytes(data)
    accepts_or_refuses(lambda: load_map(path, resolution=None if suffix == ".yaml" else 0.05))


@FUZZ
@given(st.dictionaries(st.sampled_from(MAP_KEYS), DOCUMENTS, max_size=7))
def test_random_yaml_documents_as_a_map_file(tmp_path_factory, doc):
    folder = tmp_path_factory.mktemp("fuzz")
    path = folder / "map.yaml"
    path.write_text(yaml.safe_dump(doc))
    accepts_or_refuses(lambda: load_map(path))


def scenario_tables():
    def table(section: str):
        return st.dictionaries(st.sampled_from(SCENARIO_KEYS[section]), DOCUMENTS, max_size=4)

    return st.fixed_dictionaries({}, optional={**{k: DOCUMENTS for k in TABLES[""]}, "x": DOCUMENTS,
                                               **{t: table(t) for t in TABLES if t}})


@FUZZ
@given(scenario_tables())
def test_random_scenario_documents(doc):
    if isinstance(doc.get("t_max"), (int, float)) and not isinstance(doc["t_max"], bool) and math.isfinite(doc["t_max"]):
        doc["t_max"] = min(abs(doc["t_max"]), 5.0)  # a valid document is only parsed, never run: keep it cheap
    accepts_or_refuses(lambda: parse_scenario(doc, where="fuzz.toml"))


VALID = {"seed": 0, "dt": 0.1, "t_max": 5.0, "map": {"source": "open"},
         "team": {"robots": 2, "start": [1.0, 1.0], "sensor_range": 2.0},
         "strategy": {"name": "leader", "r_lead": 6.0}}
LEAVES = [tuple(s.path.split(".")) for s in SETTINGS] + [("team", "start"), ("strategy", "r_lead"),
                                                           ("strategy", "k_att")]


@FUZZ
@given(st.lists(st.tuples(st.sampled_from(LEAVES), DOCUMENTS), min_size=1, max_size=3))
def test_a_valid_scenario_with_random_values_put_in(changes):
    accepts_or_refuses(lambda: parse_scenario(put_in(VALID, changes), where="fuzz.toml"))


def put_in(valid: dict, changes) -> dict:
    """A copy of the document ``valid`` with each ``(path, value)`` of ``changes`` put in."""
    import copy

    doc = copy.deepcopy(valid)
    for path, value in changes:
        table = doc
        for key in path[:-1]:
            if not isinstance(table.get(key), dict):
                table[key] = {}
            table = table[key]
        table[path[-1]] = value
    return doc


def leaves(doc: dict, prefix: tuple = ()) -> list[tuple]:
    """Every key path of a document, tables and values alike, and an unknown key in each table."""
    out = [prefix + ("unknown_key",)]
    for key, value in doc.items():
        out.append(prefix + (key,))
        if isinstance(value, dict):
            out += leaves(value, prefix + (key,))
    return out


SWEEP = tomllib.loads((ROOT / "sweeps" / "smoke.toml").read_text())
STUDY = tomllib.loads((ROOT / "sweeps" / "tune-smoke.toml").read_text())
STUDY["train"]["maps"], STUDY["test"]["maps"] = ["open"], ["cup"]  # built-in scenes: parsing stays cheap


@fuzz(60)
@given(st.lists(st.tuples(st.sampled_from(leaves(SWEEP)), DOCUMENTS), min_size=1, max_size=3))
def test_a_valid_sweep_with_random_values_put_in(changes):
    from troopers.experiments import parse_sweep

    accepts_or_refuses(lambda: parse_sweep(put_in(SWEEP, changes), where="fuzz-sweep.toml"))


@fuzz(40)
@given(st.lists(st.tuples(st.sampled_from(leaves(STUDY)), DOCUMENTS), min_size=1, max_size=3))
def test_a_valid_study_with_random_values_put_in(tmp_path_factory, changes):
    from troopers.tune.study import parse_study

    accepts_or_refuses(lambda: parse_study(put_in(STUDY, changes), where="fuzz-study.toml",
                                           base_dir=tmp_path_factory.mktemp("study")))


@fuzz(60)
@given(DOCUMENTS)
def test_random_documents_as_sweeps_and_studies(doc):
    from troopers.experiments import parse_sweep
    from troopers.tune.study import parse_study

    for parse in (parse_sweep, parse_study):
        accepts_or_refuses(lambda: parse(doc if isinstance(doc, dict) else {"x": doc}, where="fuzz.toml"))


def _npz(arrays: dict) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


VOXEL_ARRAYS = st.dictionaries(
    st.sampled_from(["occupied", "resolution", "name", "origin", "band", "other"]),
    st.one_of(hnp.arrays(st.sampled_from([np.bool_, np.uint8, np.int64, np.float64]), hnp.array_shapes(max_dims=4, max_side=6)),
              hnp.arrays(np.float64, (), elements=st.floats(allow_nan=True, allow_infinity=True)),
              st.text(max_size=8).map(np.array)),
    max_size=5)


@fuzz(60)
@given(st.one_of(st.binary(max_size=400), VOXEL_ARRAYS.map(_npz)), st.integers(0, 400))
def test_random_voxel_files(tmp_path_factory, data, cut_at):
    from troopers.space.voxel_file import load_voxels

    path = tmp_path_factory.mktemp("voxels") / "scene.npz"
    path.write_bytes(data if cut_at == 0 else data[:cut_at])  # whole, or cut short as by a full disk
    accepts_or_refuses(lambda: load_voxels(path))


@FUZZ
@given(st.one_of(DOCUMENTS, scenario_tables().map(lambda t: {"scenario": t, "versions": {}})))
def test_random_manifests(tmp_path_factory, doc):
    from troopers.scenario import read_manifest

    path = tmp_path_factory.mktemp("run") / "manifest.json"
    path.write_text(json.dumps(doc, allow_nan=True))
    accepts_or_refuses(lambda: read_manifest(path))


N_ROBOTS = 3
ARRAYS = st.one_of(
    st.none(), st.integers(), st.text(max_size=4), st.lists(st.booleans(), max_size=4),
    hnp.arrays(st.sampled_from([np.bool_, np.int64, np.float64, np.float32]),
               st.sampled_from([(N_ROBOTS,), (1,), (N_ROBOTS, 2), (1, 2), (N_ROBOTS, 3), (2, 2), (0, 2)])))
PATHS = st.one_of(st.none(), st.lists(st.integers()), st.dictionaries(
    st.one_of(st.integers(-2, 5), st.booleans(), st.text(max_size=2)),
    st.one_of(st.none(), hnp.arrays(np.float64, st.sampled_from([(1, 2), (3, 2), (2, 3), (2,), (0, 2)]),
                                    elements=st.floats(-5.0, 20.0) | st.just(math.nan))),
    max_size=3))
ACTIONS = st.one_of(
    st.none(), st.integers(), st.text(max_size=5),
    st.builds(lambda follow, force, paths, idle, roles, damping, guarded: troopers.Action(
        follow=follow, force=force, paths=paths if paths is not None else {}, idle=idle, roles=roles,
        damping=damping, guarded=guarded),
        follow=ARRAYS, force=ARRAYS, paths=PATHS, idle=ARRAYS, roles=ARRAYS,
        damping=st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=2)),
        guarded=st.one_of(st.booleans(), st.integers(0, 2), st.none())))


class _Replaying:
    """A strategy that returns the given actions, one a step (then stands still)."""

    name = "fuzzed"

    def __init__(self, actions):
        self.actions = actions

    def reset(self, view, rng):
        self.k = 0

    def act(self, view):
        self.k += 1
        if self.k <= len(self.actions):
            return self.actions[self.k - 1]
        return troopers.Action(follow=np.zeros(view.n_robots, dtype=bool))


def _positions_after(actions) -> tuple[str, bytes]:
    from troopers.maps import builtin_map
    from troopers.sim import Simulation
    from troopers.team import Deployment

    sim = Simulation(builtin_map("open"), Deployment(((1.0, 1.0),), robots=N_ROBOTS), _Replaying(actions),
                     troopers.SimConfig(t_max=1.0))
    try:
        sim.run(seed=3)
    except StrategyError as exc:
        return str(exc), sim.xy.tobytes()
    return "", sim.xy.tobytes()


@fuzz(120)
@given(st.lists(ACTIONS, min_size=1, max_size=3))
def test_random_actions_are_checked_and_runs_repeat_exactly(actions):
    """Whatever a strategy returns, the step either uses it or refuses it with a StrategyError,
    and the same actions give the same run to the bit (no read past an array's end)."""
    first = _positions_after(actions)
    assert _positions_after(actions) == first
    assert np.isfinite(np.frombuffer(first[1])).all()


ENV_KEYS = ["crop", "action", "observation", "reward", "max_steps", "map", "robots", "seed", "t_max", "dt",
            "sensor_range", "losses", "comm_range", "strategy", "unknown_setting", "target_spacing"]


@fuzz(60)
@given(st.dictionaries(st.sampled_from(ENV_KEYS), DOCUMENTS, max_size=3))
def test_random_environment_settings(settings_):
    from troopers.env.config import make_config

    accepts_or_refuses(lambda: make_config(**settings_))
