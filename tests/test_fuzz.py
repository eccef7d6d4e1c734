"""Fuzzing the inputs a user hands over: map files (random bytes, random YAML documents) and
scenario tables (random structured documents). Nothing may raise but a TroopersError."""

from __future__ import annotations

import math

import yaml
from hypothesis import HealthCheck, given, settings, strategies as st

from troopers.errors import TroopersError
from troopers.maps import load_map
from troopers.scenario import parse_scenario

SCALARS = st.one_of(st.none(), st.booleans(), st.integers(-10**12, 10**12),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12))
DOCUMENTS = st.recursive(SCALARS, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=8), inner, max_size=4)), max_leaves=12)
SCENARIO_KEYS = {"": ["seed", "dt", "t_max", "stall_time", "stall_distance", "map", "team", "strategy", "faults", "x"],
                 "map": ["source", "resolution"], "team": ["robots", "start", "starts", "spread", "sensor_range",
                                                            "v_max", "comm_range", "link_loss", "walls_block_links"],
                 "strategy": ["name", "plugin", "r_lead", "k_att", "beta"], "faults": ["lose"]}
MAP_KEYS = ["image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh", "mode"]
FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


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

    return st.fixed_dictionaries({}, optional={"seed": DOCUMENTS, "t_max": DOCUMENTS, "dt": DOCUMENTS,
                                               "map": table("map"), "team": table("team"),
                                               "strategy": table("strategy"), "faults": table("faults"),
                                               "x": DOCUMENTS})


@FUZZ
@given(scenario_tables())
def test_random_scenario_documents(doc):
    if isinstance(doc.get("t_max"), (int, float)) and not isinstance(doc["t_max"], bool) and math.isfinite(doc["t_max"]):
        doc["t_max"] = min(abs(doc["t_max"]), 5.0)  # a valid document is only parsed, never run: keep it cheap
    accepts_or_refuses(lambda: parse_scenario(doc, where="fuzz.toml"))


VALID = {"seed": 0, "dt": 0.1, "t_max": 5.0, "map": {"source": "open"},
         "team": {"robots": 2, "start": [1.0, 1.0], "sensor_range": 2.0},
         "strategy": {"name": "leader", "r_lead": 6.0}}
LEAVES = [("seed",), ("dt",), ("t_max",), ("map", "source"), ("map", "resolution"), ("team", "robots"),
          ("team", "start"), ("team", "starts"), ("team", "sensor_range"), ("team", "comm_range"),
          ("team", "spread"), ("team", "link_loss"), ("strategy", "name"), ("strategy", "r_lead"),
          ("strategy", "k_att"), ("strategy", "plugin"), ("faults", "lose")]


@FUZZ
@given(st.lists(st.tuples(st.sampled_from(LEAVES), DOCUMENTS), min_size=1, max_size=3))
def test_a_valid_scenario_with_random_values_put_in(changes):
    import copy

    doc = copy.deepcopy(VALID)
    for path, value in changes:
        table = doc
        for key in path[:-1]:
            table = table.setdefault(key, {})
        table[path[-1]] = value
    accepts_or_refuses(lambda: parse_scenario(doc, where="fuzz.toml"))
