"""Bad input fails loudly with a message that names the field or agent and the allowed values:
scenario fields, presets, backends, actions, reset ``options``, call order.
"""

from __future__ import annotations

import re

import gymnasium as gym
import numpy as np
import pytest
from conftest import state_options

import pe_mujoco.envs  # noqa: F401  (registers the env id)
from pe_mujoco.config import SCENARIO_FIELDS, ConfigError, Scenario, make_scenario
from pe_mujoco.envs import ENV_ID, AngularActions, PursuitEvasionEnv, PursuitEvasionVectorEnv
from pe_mujoco.grid.game import ActionError, GameStateError, GridGame

# (field, bad value, message pattern: the field and what is allowed)
BAD_FIELDS = [
    ("width", 2, r"width must be in \[3, 1024\], got 2"),
    ("width", 1025, r"width must be in \[3, 1024\]"),
    ("width", 5.0, r"width must be an int, got 5.0"),
    ("height", "7", r"height must be an int"),
    ("height", True, r"height must be an int, got True"),
    ("n_pursuers", 0, r"n_pursuers must be >= 1, got 0"),
    ("n_pursuers", None, r"n_pursuers must be an int"),
    ("n_evaders", 0, r"n_evaders must be >= 1"),
    ("n_evaders", 1.5, r"n_evaders must be an int"),
    ("max_steps", 0, r"max_steps must be >= 1"),
    ("max_steps", "100", r"max_steps must be an int"),
    ("r_s", 0.0, r"r_s must be > 0.0"),
    ("r_s", -1, r"r_s must be > 0.0"),
    ("r_s", float("nan"), r"r_s must be finite"),
    ("r_s", "5", r"r_s must be a number"),
    ("r_rep", 0, r"r_rep must be > 0.0"),
    ("r_rep", 5.0, r"r_rep must be < r_s \(5.0\), got 5.0"),
    ("r_rep", 7, r"r_rep must be < r_s"),
    ("r_rep", False, r"r_rep must be a number"),
    ("capture", "radius", r"capture must be one of \('adjacent', 'surround'\), got 'radius'"),
    ("capture", None, r"capture must be one of"),
    ("k", 0, r"k must be in \[1, 4\], got 0"),
    ("k", 5, r"k must be in \[1, 4\], got 5"),
    ("k", 2.0, r"k must be an int"),
    ("walls_count", 1, r"walls_count must be a bool, got 1"),
    ("walls_count", "yes", r"walls_count must be a bool"),
    ("evader_speed", 0, r"evader_speed must be in \[1, 8\], got 0"),
    ("evader_speed", 9, r"evader_speed must be in \[1, 8\]"),
    ("n_static_obstacles", -1, r"n_static_obstacles must be >= 0"),
    ("n_static_obstacles", 2.5, r"n_static_obstacles must be an int"),
    ("n_dynamic_obstacles", -2, r"n_dynamic_obstacles must be >= 0"),
    ("capture_reward", -1.0, r"capture_reward must be >= 0.0"),
    ("capture_reward", float("inf"), r"capture_reward must be finite"),
    ("invalid_move_penalty", -0.1, r"invalid_move_penalty must be >= 0.0"),
    ("invalid_move_penalty", [0.1], r"invalid_move_penalty must be a number"),
    ("stay_norm", 0.0, r"stay_norm must be > 0.0"),
    ("stay_norm", -1e-8, r"stay_norm must be > 0.0"),
    ("memory", 1, r"memory must be a bool, got 1"),
    ("extra_forces", ["flank", "orbit"], r"extra_forces: unknown name\(s\) orbit; "
                                         r"allowed: flank,search,sep_p"),
    ("extra_forces", ["flank", "flank"], r"extra_forces: duplicate name\(s\) flank"),
    ("extra_forces", "flank", r"extra_forces must be a list of names"),
    ("history", -1, r"history must be in \[0, 32\], got -1"),
    ("history", 33, r"history must be in \[0, 32\], got 33"),
    ("history", True, r"history must be an int, got True"),
    ("dead_reckoning", 1, r"dead_reckoning must be a bool, got 1"),
    ("dead_reckoning", "true", r"dead_reckoning must be a bool"),
]


def test_every_scenario_field_has_bad_value_cases():
    assert {f for f, _, _ in BAD_FIELDS} == set(SCENARIO_FIELDS)


@pytest.mark.parametrize(("field", "value", "pattern"), BAD_FIELDS)
def test_invalid_scenario_field(field, value, pattern):
    with pytest.raises(ConfigError, match=pattern):
        Scenario(**{field: value})
    with pytest.raises(ConfigError, match=pattern):
        make_scenario("paper", **{field: value})
    with pytest.raises(ConfigError, match=pattern):
        gym.make(ENV_ID, **{field: value})


@pytest.mark.parametrize("fields", [{"n_pursuers": 9, "width": 3, "height": 3},
                                    {"width": 4, "height": 4, "n_static_obstacles": 10,
                                     "n_dynamic_obstacles": 3, "n_pursuers": 2}])
def test_too_many_bodies_for_the_grid(fields):
    with pytest.raises(ConfigError, match=r"must fit in width\*height = (9|16) cells"):
        Scenario(**fields)


def test_unknown_field_names():
    allowed = re.escape(str(list(SCENARIO_FIELDS)))
    with pytest.raises(ConfigError, match=rf"unknown scenario field\(s\) \['n_pursuer'\]; "
                                          rf"allowed: {allowed}"):
        make_scenario("paper", n_pursuer=3)
    with pytest.raises(ConfigError, match=r"unknown scenario field\(s\) \['speed'\]"):
        make_scenario({"speed": 2})
    with pytest.raises(ConfigError, match=r"unknown scenario field\(s\) \['grid'\]"):
        Scenario().replace(grid=3)
    with pytest.raises(ConfigError, match=rf"got an unexpected keyword argument 'n_pursuer'; "
                                          rf"allowed: the scenario fields {allowed}"):
        gym.make(ENV_ID, n_pursuer=3)
    with pytest.raises(ConfigError, match=r"unexpected keyword argument 'speed'.*scenario fields"):
        gym.make_vec(ENV_ID, num_envs=2, speed=2)


def test_unknown_preset_and_scenario_type():
    with pytest.raises(ConfigError, match=r"unknown scenario preset 'papers'; allowed: .*"
                                          r"'paper'.*'surround-k2'"):
        make_scenario("papers")
    with pytest.raises(ConfigError, match=r"unknown scenario preset 'nope'"):
        gym.make(ENV_ID, scenario="nope")
    with pytest.raises(ConfigError, match=r"scenario must be a preset name .*, a Scenario or "
                                          r"a dict, got int"):
        make_scenario(3)


@pytest.mark.parametrize("backend", ["nope", "Grid", None, 3])
def test_unknown_backend(backend):
    with pytest.raises(ConfigError, match=r"backend must be one of \('grid', 'mujoco'\)"):
        gym.make(ENV_ID, backend=backend)
    with pytest.raises(ConfigError, match=r"backend must be one of"):
        gym.make_vec(ENV_ID, num_envs=2, backend=backend)


def test_bad_front_arguments():
    with pytest.raises(ValueError, match=r"render_mode must be None or one of \('rgb_array',\)"):
        PursuitEvasionEnv(render_mode="video")
    with pytest.raises(ValueError, match=r"autoreset_mode must be one of \['NextStep', "
                                         r"'SameStep'\], got 'Disabled'"):
        PursuitEvasionVectorEnv(num_envs=2, autoreset_mode="Disabled")
    with pytest.raises(ValueError, match=r"num_envs must be an int >= 1, got 0"):
        PursuitEvasionVectorEnv(num_envs=0)
    with pytest.raises(ValueError, match=r"num_envs must be an int >= 1, got True"):
        GridGame(Scenario(), True)


# ------------------------------------------------------------------------- actions
BAD_ACTIONS = [
    (np.zeros(10), r"actions must be integers in \{0, 1, 2, 3, 4\} .* got dtype float64"),
    (np.zeros(10, np.float32), r"must be integers .* got dtype float32"),
    (np.zeros(10, bool), r"must be integers .* got dtype bool"),
    (np.zeros(9, int), r"actions must have shape \(10,\), got \(9,\)"),
    (np.zeros((1, 10), int), r"actions must have shape \(10,\), got \(1, 10\)"),
    (np.array([4] * 7 + [5, 4, 4]), r"action 5 of pursuer_7 is out of range; allowed: "
                                    r"0 up, 1 down, 2 left, 3 right, 4 stay"),
    (np.array([-1] + [4] * 9), r"action -1 of pursuer_0 is out of range"),
    (["up"] * 10, r"must be integers"),
]


@pytest.mark.parametrize(("action", "pattern"), BAD_ACTIONS)
def test_bad_actions_on_the_single_env(action, pattern):
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    with pytest.raises(ActionError, match=pattern):
        env.step(action)


def test_bad_actions_on_the_vector_env_name_the_env():
    venv = gym.make_vec(ENV_ID, num_envs=3)
    venv.reset(seed=0)
    acts = np.full((3, 10), 4)
    acts[2, 6] = 9
    with pytest.raises(ActionError, match=r"action 9 of pursuer_6 of env 2 is out of range"):
        venv.step(acts)
    with pytest.raises(ActionError, match=r"must have shape \(3, 10\), got \(10,\)"):
        venv.step(np.full(10, 4))
    with pytest.raises(ActionError, match=r"got dtype float64"):
        venv.step(acts.astype(float))


def test_bad_continuous_actions():
    env = AngularActions(gym.make(ENV_ID, n_pursuers=3))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions must have shape \(3, 2\).*got \(3,\)"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match=r"actions must be finite"):
        env.step(np.array([[np.nan, 0.0], [0, 0], [0, 0]]))


# ------------------------------------------------------------------- reset options
SMALL = {"width": 5, "height": 4, "n_pursuers": 2, "n_evaders": 1, "n_static_obstacles": 1,
         "n_dynamic_obstacles": 1}
GOOD = state_options([(0, 0), (1, 0)], [(4, 3)], [(2, 2)], [(3, 1)], headings=[0])
BAD_OPTIONS = [
    ({"pursuers": [[0, 0], [0, 0]]}, r"options\['pursuers'\]\[1\] = \[0, 0\] overlaps "
                                     r"options\['pursuers'\]\[0\]"),
    ({"evaders": [[2, 2]]}, r"options\['(evaders|obstacles)'\]\[0\] = \[2, 2\] overlaps "
                            r"options\['(obstacles|evaders)'\]\[0\]"),
    ({"dynamic_obstacles": [[0, 0]]}, r"options\['dynamic_obstacles'\]\[0\] = \[0, 0\] "
                                      r"overlaps options\['pursuers'\]\[0\]"),
    ({"pursuers": [[0, 0], [5, 0]]}, r"options\['pursuers'\]\[1\] = \[5, 0\] is outside the "
                                     r"5x4 grid \(0 <= x < 5, 0 <= y < 4\)"),
    ({"evaders": [[0, -1]]}, r"options\['evaders'\]\[0\] = \[0, -1\] is outside"),
    ({"obstacles": [[1, 4]]}, r"options\['obstacles'\]\[0\] = \[1, 4\] is outside"),
    ({"pursuers": [[0, 0]]}, r"options\['pursuers'\] must hold 2 cells \(the scenario's "
                             r"count\), got 1"),
    ({"obstacles": []}, r"options\['obstacles'\] must hold 1 cells .* got 0"),
    ({"pursuers": [[0.5, 0], [1, 1]]}, r"options\['pursuers'\] must be a list of integer "
                                       r"\[x, y\] cells"),
    ({"evaders": [[1, 2, 3]]}, r"options\['evaders'\] must be a list of integer \[x, y\]"),
    ({"headings": [4]}, r"options\['headings'\] must be 1 ints in \{0 up, 1 down, 2 left, "
                        r"3 right\}, got \[4\]"),
    ({"headings": [0, 1]}, r"options\['headings'\] must be 1 ints"),
    ({"headings": [0.0]}, r"options\['headings'\] must be 1 ints"),
    ({"walls": []}, r"unknown options key\(s\) \['walls'\]; allowed: \['pursuers', "
                    r"'evaders', 'obstacles', 'dynamic_obstacles', 'headings'\]"),
]


def test_good_options_are_accepted():
    env = gym.make(ENV_ID, **SMALL)
    env.reset(seed=0, options=GOOD)
    back = env.unwrapped.backend
    assert back.pursuers[0].tolist() == [[0, 0], [1, 0]]
    assert back.dynamic_obstacles[0].tolist() == [[3, 1]]


@pytest.mark.parametrize(("change", "pattern"), BAD_OPTIONS)
def test_invalid_options_state(change, pattern):
    env = gym.make(ENV_ID, **SMALL)
    with pytest.raises(ValueError, match=pattern):
        env.reset(seed=0, options={**GOOD, **change})
    venv = gym.make_vec(ENV_ID, num_envs=2, **SMALL)
    with pytest.raises(ValueError, match=pattern):
        venv.reset(seed=0, options={**GOOD, **change})


def test_options_must_be_a_dict():
    env = gym.make(ENV_ID)
    with pytest.raises(ValueError, match=r"options must be a dict with keys \('pursuers', "):
        env.reset(seed=0, options=[[0, 0]])


def test_bad_seeds():
    game = GridGame(Scenario(), 2)
    with pytest.raises(ValueError, match=r"seed must be a non-negative int or None, got -3"):
        game.reset(seeds=[0, -3])
    with pytest.raises(ValueError, match=r"reset got 1 seeds and 2 options for 2 environments"):
        game.reset(seeds=[0])
    venv = gym.make_vec(ENV_ID, num_envs=2)
    with pytest.raises(ValueError, match=r"seed list must have num_envs = 2 entries, got 3"):
        venv.reset(seed=[1, 2, 3])


# --------------------------------------------------------------------- call order
def test_step_before_reset():
    with pytest.raises(GameStateError, match=r"env 0: step\(\) called before reset\(\)"):
        PursuitEvasionEnv().step(np.full(10, 4))
    game = GridGame(Scenario(), 3)
    game.reset(envs=[0, 2])
    with pytest.raises(GameStateError, match=r"env 1: step\(\) called before reset\(\)"):
        game.step(np.full((3, 10), 4))
    with pytest.raises(RuntimeError, match=r"step\(\) called before reset\(\)"):
        PursuitEvasionVectorEnv(num_envs=2).step(np.full((2, 10), 4))


def test_step_after_the_episode_ended():
    env = gym.make(ENV_ID, max_steps=2)
    env.reset(seed=0)
    env.step(np.full(10, 4))
    *_, truncated, _ = env.step(np.full(10, 4))
    assert truncated
    with pytest.raises(GameStateError, match=r"env 0: step\(\) called after the episode "
                                             r"ended; call reset\(\) first"):
        env.step(np.full(10, 4))
    env.reset()
    env.step(np.full(10, 4))  # a reset clears it
