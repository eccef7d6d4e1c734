"""The RL environments: PettingZoo and Gymnasium API checks, determinism, losses, truncation,
observations against the belief map, rewards, rendering and the CEM example."""

from __future__ import annotations

import importlib.util
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.slow  # the fast tier (pytest -m "not slow") leaves these out: CONTRIBUTING.md

gymnasium = pytest.importorskip("gymnasium")
pytest.importorskip("pettingzoo")

from gymnasium.utils.env_checker import check_env  # noqa: E402
from pettingzoo.test import api_test, parallel_api_test  # noqa: E402
from pettingzoo.utils.conversions import parallel_to_aec  # noqa: E402

from troopers import Scenario  # noqa: E402
from troopers.env import ENV_ID, TroopersGymEnv, gym_env, parallel_env  # noqa: E402
from troopers.env.config import MAX_CROP  # noqa: E402
from troopers.errors import ScenarioError  # noqa: E402

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "cem_linear_policy.py"
SMALL = dict(map="open", robots=3, crop=16)


def small(**kw):
    return parallel_env(**{**SMALL, "max_steps": 60, **kw})


def rollout(env, seed: int, steps: int, action_seed: int = 0):
    """Observations and rewards of ``steps`` steps with actions drawn by a seeded generator."""
    rng = np.random.default_rng(action_seed)
    obs, _ = env.reset(seed=seed)
    trace = [obs]
    for _ in range(steps):
        if not env.agents:
            break
        if env.config.action == "velocity":
            actions = {a: rng.uniform(-1, 1, env.action_space(a).shape).astype(np.float32) for a in env.agents}
        else:
            actions = {a: int(rng.integers(env.config.k_targets)) for a in env.agents}
        obs, rew, term, trunc, _ = env.step(actions)
        trace.append((obs, rew, term, trunc))
    return trace


def same(a, b) -> bool:
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and np.array_equal(a, b)
    return a == b


# ------------------------------------------------------------------------------ the APIs
@pytest.mark.parametrize("kw", [{}, {"action": "frontier", "reward": "individual"}])
def test_pettingzoo_parallel_api(kw):
    parallel_api_test(small(**kw), num_cycles=80)


@pytest.mark.parametrize("kw", [{}, {"action": "frontier"}])
def test_pettingzoo_aec_api(kw):
    api_test(parallel_to_aec(small(**kw)), num_cycles=80)


@pytest.mark.parametrize("action", ["velocity", "frontier"])
def test_gymnasium_check_env(action):
    env = gymnasium.make(ENV_ID, map="open", robots=2, crop=16, max_steps=40, action=action)
    assert isinstance(env.unwrapped, TroopersGymEnv)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # check_env reports problems as warnings too
        check_env(env.unwrapped)


def test_the_id_also_imports_the_package():
    env = gymnasium.make("troopers.env:" + ENV_ID, map="open", robots=1, crop=8, max_steps=5)
    obs, _ = env.reset(seed=0)
    assert obs["map"].shape == (1, 5, 8, 8) and obs["active"].tolist() == [1]


# --------------------------------------------------------------------------- determinism
@pytest.mark.parametrize("action", ["velocity", "frontier"])
def test_two_rollouts_with_the_same_seed_are_identical(action):
    a = rollout(small(action=action), seed=4, steps=40)
    b = rollout(small(action=action), seed=4, steps=40)
    assert same(a, b)
    env = small(action=action)  # and a reused env gives the same after another episode
    rollout(env, seed=9, steps=10)
    assert same(rollout(env, seed=4, steps=40), a)
    assert not same(rollout(small(action=action), seed=5, steps=40), a)


def test_resets_without_a_seed_follow_the_last_seed():
    def starts(env):  # the deployment differs with the seed
        out = []
        for seed in (3, None, None):
            env.reset(seed=seed)
            out.append(env.sim.xy.copy())
        return out

    a, b = starts(small()), starts(small())
    assert same(a, b) and not same(a[0], a[1]) and not same(a[1], a[2])
    env = small(seed=7)  # no seed ever given: the scenario's
    env.reset()
    other = small()
    other.reset(seed=7)
    assert same(env.sim.xy, other.sim.xy)


# ----------------------------------------------------------------------- episode ends
def test_lost_robot_terminates_and_leaves_the_agents():
    env = small(losses=[(1, 0.5)])
    env.reset(seed=0)
    for k in range(8):
        _, _, term, trunc, _ = env.step({a: [0.3, 0.3] for a in env.agents})
        if k < 5:
            assert env.agents == ["robot_0", "robot_1", "robot_2"] and not any(term.values())
        elif k == 5:  # the step that starts at t = 0.5 s loses robot 1
            assert term == {"robot_0": False, "robot_1": True, "robot_2": False}
            assert not any(trunc.values())
            assert env.agents == ["robot_0", "robot_2"]
        else:
            assert set(term) == {"robot_0", "robot_2"}
    assert not env.sim.active[1]


def test_timeout_truncates_every_agent():
    env = small(max_steps=10)
    env.reset(seed=0)
    for k in range(10):
        _, _, term, trunc, _ = env.step({a: [0.0, 0.0] for a in env.agents})
        assert all(trunc.values()) == (k == 9) and not any(term.values())
    assert env.agents == [] and env.sim.termination == "timeout"
    with pytest.raises(RuntimeError, match="reset"):
        env.step({})


def test_complete_terminates_every_agent():
    env = parallel_env(map="gen:rooms:2:width_m=4:height_m=4", robots=2, crop=16, action="frontier",
                       max_steps=3000)
    env.reset(seed=0)
    while env.agents:
        _, _, term, trunc, infos = env.step({a: 0 for a in env.agents})
    assert env.sim.termination == "complete"
    assert all(term.values()) and not any(trunc.values())
    assert infos["robot_0"]["explored_fraction"] > 0.99


# ------------------------------------------------------------------------- observations
@pytest.mark.parametrize("map_", ["paper-fig3", "gen:rooms:2:width_m=4.3:height_m=3.1"])
def test_crop_is_the_belief_map_around_the_robot(map_):
    """Also on a map whose rows are not whole bytes of frontier bits (86 cells)."""
    env = parallel_env(map=map_, robots=3, crop=24, max_steps=100)
    rollout(env, seed=2, steps=30)
    sim = env.sim
    obs = env._observe(np.arange(3))
    belief = sim.beliefs[0]
    known = np.pad(belief.known, 24, constant_values=1)  # outside the map: occupied
    frontier = np.pad(belief.frontier_map(), 24, constant_values=False)
    for i in range(3):
        r, c = np.floor(sim.xy[i, ::-1]).astype(int) - 12 + 24
        window = known[r : r + 24, c : c + 24]
        m = obs[f"robot_{i}"]["map"]
        assert m.shape == (5, 24, 24) and m.dtype == np.uint8
        assert np.array_equal(m[0], window == 0) and np.array_equal(m[1], window == 1)
        assert np.array_equal(m[2], window == -1)
        assert np.array_equal(m[3], frontier[r : r + 24, c : c + 24])
        others = np.zeros((24, 24), bool)
        for j in set(range(3)) - {i}:
            a, b = np.floor(sim.xy[j, ::-1]).astype(int) + 24 - np.array([r, c])
            if 0 <= a < 24 and 0 <= b < 24:
                others[a, b] = True
        assert np.array_equal(m[4], others)
        assert m[0, 12, 12] == 1  # the robot's own cell, at the centre, is known free


def test_velocity_command_is_reached_in_one_step():
    env = parallel_env(map="open", robots=1, crop=8, max_steps=20)
    env.reset(seed=0)
    obs, *_ = env.step({"robot_0": np.array([0.6, -0.2], np.float32)})
    assert np.allclose(env.sim.vel[0], [0.6, -0.2]) and np.allclose(obs["robot_0"]["velocity"], [0.6, -0.2])
    env.step({"robot_0": np.array([1.0, 1.0], np.float32)})  # a corner of the box: capped at v_max
    assert np.hypot(*env.sim.vel[0]) == pytest.approx(1.0)


def test_state_is_the_global_view():
    env = small()
    rollout(env, seed=0, steps=5)
    s = env.state()
    assert s.shape == env.state_space.shape == (5, 200, 200) and s in env.state_space
    assert s[4].sum() == len(np.unique(np.floor(env.sim.xy).astype(int), axis=0))
    assert np.array_equal(s[2], env.sim.beliefs[0].known < 0)


def test_frontier_observation_offers_the_closest_targets():
    env = small(action="frontier", k_targets=3)
    obs, _ = env.reset(seed=1)
    o = obs["robot_0"]
    assert o["action_mask"].tolist() == [1, 1, 1]
    d = np.hypot(*o["targets"].T)
    assert np.all(np.diff(d) >= -1e-6)  # closest first


# ------------------------------------------------------------------------------ rewards
def test_individual_rewards_add_up_to_the_shared_reward():
    kw = dict(map="paper-fig3", robots=3, crop=16, max_steps=80, collision_penalty=0.0)
    a = rollout(parallel_env(reward="individual", **kw), seed=3, steps=80)
    b = rollout(parallel_env(reward="shared", **kw), seed=3, steps=80)
    total = 0.0
    for (_, ra, _, _), (_, rb, _, _) in zip(a[1:], b[1:]):
        assert sum(ra.values()) == pytest.approx(next(iter(rb.values())), abs=1e-9)
        assert len(set(rb.values())) == 1
        total += sum(ra.values())
    assert total > 1.0  # m^2: the team explored something


def test_blocked_moves_are_penalised():
    env = parallel_env(map="open", robots=1, crop=8, max_steps=60, starts=[(0.5, 1.0)], collision_penalty=0.25)
    env.reset(seed=0)
    seen = env.sim.n_seen
    blocked = []
    for _ in range(20):  # into the west wall
        _, rew, _, _, infos = env.step({"robot_0": np.array([-1.0, 0.0], np.float32)})
        area = (env.sim.n_seen - seen) * env.sim.resolution ** 2
        seen = env.sim.n_seen
        blocked.append(infos["robot_0"]["blocked"])
        assert rew["robot_0"] == pytest.approx(area - 0.25 * blocked[-1])
    assert blocked[0] is False and all(blocked[-5:])


# ------------------------------------------------------------------------------- gym env
def test_gym_env_is_the_team_as_one_agent():
    env = gym_env(map="open", robots=3, crop=16, max_steps=30, losses=[(2, 0.3)])
    obs, info = env.reset(seed=0)
    assert obs["map"].shape == (3, 5, 16, 16) and obs["velocity"].shape == (3, 2)
    assert env.action_space.shape == (3, 2)
    total, steps = 0.0, 0
    while True:
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        total += reward
        steps += 1
        if terminated or truncated:
            break
    assert obs["active"].tolist() == [1, 1, 0]
    assert truncated and not terminated and steps == 30 and info["termination"] == "timeout"
    assert env.action_space.contains(env.action_space.sample()) and isinstance(total, float)
    frontier = gym_env(map="open", robots=2, crop=8, max_steps=5, action="frontier")
    assert frontier.action_space == gymnasium.spaces.MultiDiscrete([4, 4])


# ------------------------------------------------------------------------------ rendering
def test_rgb_array_frame():
    env = small(render_mode="rgb_array")
    rollout(env, seed=0, steps=3)
    frame = env.render()
    assert frame.shape == (400, 400, 3) and frame.dtype == np.uint8
    assert (frame == [31, 119, 180]).all(axis=2).any()  # robots drawn
    quiet = small()
    quiet.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert quiet.render() is None


# ------------------------------------------------------------------------------ 3-D scenes
CITY = dict(map="gen:city:2:nx=40:ny=40:nz=12", robots=2, crop=8)


@pytest.mark.parametrize("kw", [{}, {"action": "frontier"}])
def test_the_apis_hold_in_a_3d_scene(kw):
    parallel_api_test(parallel_env(**CITY, max_steps=40, **kw), num_cycles=40)
    env = gymnasium.make(ENV_ID, **CITY, max_steps=20, **kw).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env)
    obs, _ = env.reset(seed=0)
    assert obs["map"].shape == (2, 5, 8, 8, 8) and obs["velocity"].shape == (2, 3)


def test_a_3d_crop_is_the_belief_cube_around_the_mav_with_the_band_closed():
    env = parallel_env(**{**CITY, "robots": 3, "crop": 12}, max_steps=100)
    rollout(env, seed=2, steps=25)
    sim = env.sim
    obs = env._observe(np.arange(3))
    belief, (k_lo, k_hi) = sim.beliefs[0], sim.band
    known = belief.known.copy()
    known[:k_lo] = 1  # below the band's floor and above its ceiling: occupied, as outside the scene
    known[k_hi + 1:] = 1
    known = np.pad(known, 12, constant_values=1)
    frontier = np.pad(belief.frontier_map(), 12, constant_values=False)
    for i in range(3):
        k, r, c = np.floor(sim.pos[i, ::-1]).astype(int) - 6 + 12
        window = known[k: k + 12, r: r + 12, c: c + 12]
        m = obs[f"robot_{i}"]["map"]
        assert m.shape == (5, 12, 12, 12) and m.dtype == np.uint8
        assert np.array_equal(m[0], window == 0) and np.array_equal(m[1], window == 1)
        assert np.array_equal(m[2], window == -1)
        assert np.array_equal(m[3], frontier[k: k + 12, r: r + 12, c: c + 12])
        others = np.zeros((12, 12, 12), bool)
        for j in set(range(3)) - {i}:
            a, b, d = np.floor(sim.pos[j, ::-1]).astype(int) + 12 - np.array([k, r, c])
            if 0 <= a < 12 and 0 <= b < 12 and 0 <= d < 12:
                others[a, b, d] = True
        assert np.array_equal(m[4], others)
        assert m[0, 6, 6, 6] == 1  # the MAV's own voxel, at the centre, is known free


def test_a_3d_velocity_command_is_reached_and_the_reward_is_the_new_volume():
    env = parallel_env(**{**CITY, "robots": 1}, max_steps=20, collision_penalty=0.0)
    env.reset(seed=0)
    seen = env.sim.n_seen
    obs, rew, *_ = env.step({"robot_0": np.array([0.6, -0.2, 0.3], np.float32)})
    assert np.allclose(env.sim.vel[0], [0.6, -0.2, 0.3]) and np.allclose(obs["robot_0"]["velocity"], [0.6, -0.2, 0.3])
    assert rew["robot_0"] == pytest.approx((env.sim.n_seen - seen) * env.sim.resolution ** 3)
    env.step({"robot_0": np.array([1.0, 1.0, 1.0], np.float32)})  # a corner of the box: capped at v_max
    assert np.linalg.norm(env.sim.vel[0]) == pytest.approx(1.0)
    with pytest.raises(ValueError, match=r"3 numbers \(vx, vy, vz\)"):
        env.step({"robot_0": np.array([1.0, 0.0], np.float32)})


def test_frontier_agents_explore_a_small_city_completely():
    env = parallel_env(**{**CITY, "robots": 3}, action="frontier", max_steps=600, render_mode="rgb_array")
    obs, _ = env.reset(seed=0)
    assert obs["robot_0"]["targets"].shape == (4, 3)
    while env.agents:
        obs, _, term, _, infos = env.step({a: 0 for a in env.agents})
    assert env.sim.termination == "complete" and all(term.values())
    state = env.state()
    assert state.shape == env.state_space.shape == (5, 12, 40, 40) and state in env.state_space
    assert state[2].sum() == (env.sim.beliefs[0].known < 0).sum()
    frame = env.render()
    assert frame.shape == (400, 400, 3) and (frame == [31, 119, 180]).all(axis=2).any()


def test_individual_rewards_add_up_to_the_shared_reward_in_3d_too():
    """The credit of each new voxel in a MAV's ball, shared out: one sub-team's sum is the team's
    new volume in every step, and the MAVs' shares differ."""
    kw = dict(**{**CITY, "robots": 3}, max_steps=40, collision_penalty=0.0)
    a = rollout(parallel_env(reward="individual", **kw), seed=3, steps=40)
    b = rollout(parallel_env(reward="shared", **kw), seed=3, steps=40)
    spread = 0.0
    for (_, ra, _, _), (_, rb, _, _) in zip(a[1:], b[1:]):
        assert sum(ra.values()) == pytest.approx(next(iter(rb.values())), abs=1e-9)
        spread = max(spread, max(ra.values()) - min(ra.values()))
    assert spread > 0.0


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("kw, match", [
    ({"crop": 0}, "crop"), ({"action": "jump"}, "action"), ({"reward": "gold"}, "reward"),
    ({"k_targets": 0}, "k_targets"), ({"collision_penalty": -1.0}, "collision_penalty"),
    ({"render_mode": "human"}, "render_mode"), ({"colour": "red"}, "unknown environment setting 'colour'"),
    ({"strategy": "leader"}, "strategy"), ({"max_steps": 5, "t_max": 3.0}, "not both"),
    ({"max_steps": 0}, "max_steps"), ({"robots": 0}, "robots"),
])
def test_bad_arguments_are_rejected(kw, match):
    with pytest.raises(ScenarioError, match=match):
        parallel_env(map="open", **kw)


@pytest.mark.parametrize("make", [parallel_env, gym_env])
@pytest.mark.parametrize("kw, message", [
    ({"crop": 200000}, "crop = 200000: must be an integer from 1 to 1024 (cells)"),
    ({"crop": MAX_CROP + 1}, "crop = 1025: must be an integer from 1 to 1024 (cells)"),
    ({"k_targets": 10**9, "action": "frontier"}, "k_targets = 1000000000: must be an integer from 1 to 1024 (targets)"),
    ({"max_steps": 10**400}, "max_steps = 1000000000"),
])
def test_size_settings_are_bounded_before_anything_is_allocated(monkeypatch, make, kw, message):
    import troopers.env.parallel as parallel

    def no_simulation(*args, **kwargs):
        raise AssertionError("a simulation was built for a refused setting")

    monkeypatch.setattr(parallel, "build_simulation", no_simulation)
    with pytest.raises(ScenarioError) as info:
        make(map="open", **kw)
    assert str(info.value).startswith(message) and "\n" not in str(info.value)


def test_the_largest_crop_works():
    env = parallel_env(map="open", robots=1, crop=MAX_CROP, max_steps=2)
    obs, _ = env.reset(seed=0)
    assert obs["robot_0"]["map"].shape == (5, MAX_CROP, MAX_CROP) and obs["robot_0"] in env.observation_space("robot_0")


@pytest.mark.parametrize("make", [parallel_env, gym_env])
def test_an_environment_too_large_for_memory_is_refused_before_its_buffers(monkeypatch, make):
    monkeypatch.setenv("TROOPERS_MAX_RUN_BYTES", str(100 * 2**20))  # the run itself fits, its crops do not
    with pytest.raises(ScenarioError, match=r"this environment would need about .* GiB \(observation crops and "
                                            r"spaces: .*\), more than the 0.1 GiB allowed; reduce crop"):
        make(map="open", robots=4, crop=MAX_CROP)
    make(map="open", robots=4, crop=64, max_steps=5)  # within the limit


def test_a_target_spacing_larger_than_the_map_offers_one_target_per_map():
    env = parallel_env(map="open", robots=1, crop=8, max_steps=5, action="frontier", target_spacing=1e300)
    obs, _ = env.reset(seed=0)
    assert env._spacing == max(env.sim.grid.shape) and obs["robot_0"]["action_mask"].sum() >= 1
    env.step({"robot_0": 0})


def test_individual_reward_windows_are_no_larger_than_the_map():
    kw = dict(map="gen:rooms:2:width_m=4:height_m=4", robots=2, crop=8, max_steps=20, sensor_range=1e6,
              collision_penalty=0.0)
    env = parallel_env(reward="individual", **kw)
    assert env._credit.before.shape[1] <= (2 * max(env.sim.grid.shape) + 1) ** 2
    a = rollout(env, seed=1, steps=20)
    b = rollout(parallel_env(reward="shared", **kw), seed=1, steps=20)
    for (_, ra, _, _), (_, rb, _, _) in zip(a[1:], b[1:]):  # still the shared reward, split
        assert sum(ra.values()) == pytest.approx(next(iter(rb.values())), abs=1e-9)


def test_bad_actions_and_gym_reward_are_rejected():
    env = small(render_mode="rgb_array")
    for call in (env.state, env.render, lambda: env.step({})):
        with pytest.raises(RuntimeError, match="reset"):
            call()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="2 numbers"):
        env.step({"robot_0": [1.0, 2.0, 3.0]})
    with pytest.raises(ValueError, match="unknown agent"):
        env.step({"robot_9": [0.0, 0.0]})
    with pytest.raises(ScenarioError, match="reward"):
        gym_env(map="open", reward="individual")


def test_a_scenario_object_and_a_ready_name():
    env = parallel_env(Scenario(map="open", robots=2, t_max=1.0), crop=8)
    assert env.possible_agents == ["robot_0", "robot_1"] and env.config.max_steps == 10
    assert parallel_env("default", crop=8).config.scenario.map == "paper-fig3"


# ------------------------------------------------------------------------------ example
def test_cem_example_return_rises():
    spec = importlib.util.spec_from_file_location("cem_linear_policy", EXAMPLE)
    cem = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = cem  # (its dataclass looks its module up)
    try:
        spec.loader.exec_module(cem)
    finally:
        del sys.modules[spec.name]
    env = parallel_env(map="paper-fig3", robots=2, crop=32, max_steps=60)
    history = cem.cem(env, iterations=5, population=8, seeds=(0,))
    # measured (seed 0): population mean -2.0 -> 10.5 m^2, mean policy 0.9 -> 12.8 m^2
    assert history[-1].population_mean > history[0].population_mean + 5.0
    assert history[-1].mean_policy > history[0].mean_policy + 5.0


def test_the_examples_of_docs_rl_run(tmp_path, monkeypatch):
    text = (Path(__file__).resolve().parents[1] / "docs" / "rl.md").read_text(encoding="utf-8")
    blocks = [b.split("```", 1)[0] for b in text.split("```python\n")[1:]]
    assert len(blocks) == 4  # (the 3-D one included)
    monkeypatch.chdir(tmp_path)
    for block in blocks:
        exec(compile(block, "docs/rl.md", "exec"), {})
    assert (tmp_path / "frame.png").stat().st_size > 0
