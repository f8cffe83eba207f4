"""How gymnasium users reach the env, and the conventions their tools rely on.

Registration runs in fresh interpreters: whether ``import pe_mujoco`` registers the id, and
what it loads doing so, can only be seen before anything else has been imported.
"""

from __future__ import annotations

import os
import pickle
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import pe_mujoco
from pe_mujoco.config import SCENARIO_FIELDS, ConfigError, UnexpectedKeywordError
from pe_mujoco.envs import ENV_ID, PursuitEvasionEnv, PursuitEvasionVectorEnv
from pe_mujoco.physics.config import PHYSICS_FIELDS

ROOT = Path(__file__).resolve().parents[1]
SMALL = {"width": 6, "height": 6, "n_pursuers": 3, "n_evaders": 1, "max_steps": 3}
HEAVY = ("torch", "mujoco")


def run_fresh(code: str) -> str:
    """Run ``code`` in a new interpreter (this checkout first on the path); its stdout."""
    prelude = ("import sys\n"
               "def loaded(*names):\n"
               "    return sorted(n for n in names if n in sys.modules)\n")
    done = subprocess.run([sys.executable, "-c", prelude + textwrap.dedent(code)],
                          cwd=ROOT, env={**os.environ, "MUJOCO_GL": "egl"},
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return done.stdout


# ------------------------------------------------------------------------- registration
def test_import_registers_the_id_without_loading_the_game_torch_or_mujoco():
    out = run_fresh(f"""
        import pe_mujoco
        print(loaded("gymnasium"), loaded{HEAVY}, loaded("pe_mujoco.envs.gym_env",
              "pe_mujoco.grid.game", "numba"))
        import gymnasium as gym
        print(pe_mujoco.ENV_ID in gym.registry)
        env = gym.make("pe_mujoco/PursuitEvasion-v0", **{SMALL})
        obs, info = env.reset(seed=0)
        env.step(env.action_space.sample())
        print(type(env.unwrapped).__name__, obs.shape, loaded{HEAVY})
    """)
    assert out.splitlines() == ["['gymnasium'] [] []", "True",
                                "PursuitEvasionEnv (3, 53) []"]


def test_module_prefixed_id_works_without_importing_the_package():
    out = run_fresh("""
        import gymnasium as gym
        print(loaded("pe_mujoco"))
        env = gym.make("pe_mujoco:pe_mujoco/PursuitEvasion-v0")
        obs, info = env.reset(seed=0)
        print(env.unwrapped.spec.id, obs.shape)
    """)
    assert out.splitlines() == ["[]", "pe_mujoco/PursuitEvasion-v0 (10, 53)"]


def test_make_vec_after_import_returns_the_native_vector_env():
    out = run_fresh(f"""
        import gymnasium as gym
        import pe_mujoco
        venv = gym.make_vec("pe_mujoco/PursuitEvasion-v0", num_envs=3, **{SMALL})
        obs, infos = venv.reset(seed=0)
        venv.step(venv.action_space.sample())
        print(type(venv).__name__, obs.shape, loaded{HEAVY})
    """)
    assert out.splitlines() == ["PursuitEvasionVectorEnv (3, 3, 53) []"]


def test_registering_again_changes_nothing():
    spec = gym.spec(ENV_ID)
    pe_mujoco.register_envs()
    assert gym.spec(ENV_ID) is spec
    assert spec.entry_point == "pe_mujoco.envs.gym_env:PursuitEvasionEnv"
    assert spec.vector_entry_point == "pe_mujoco.envs.vector_env:PursuitEvasionVectorEnv"


# ----------------------------------------------------------- unknown keyword arguments
def _check_unexpected_keyword(err: BaseException, name: str, allowed: tuple[str, ...]) -> None:
    assert isinstance(err, TypeError) and isinstance(err, ConfigError)
    assert type(err) is UnexpectedKeywordError
    message = str(err)
    assert f"got an unexpected keyword argument '{name}'; allowed: " in message
    missing = [field for field in allowed if f"'{field}'" not in message]
    assert not missing, message
    # gymnasium re-raises as type(e)(message); async vector envs pickle it across processes
    again = type(err)(message)
    assert str(again) == message and isinstance(again, TypeError)
    assert str(pickle.loads(pickle.dumps(err))) == message


@pytest.mark.parametrize("backend, allowed", [("grid", SCENARIO_FIELDS),
                                              ("mujoco", SCENARIO_FIELDS + PHYSICS_FIELDS)])
def test_unknown_keyword_is_a_type_error_listing_the_allowed_names(backend, allowed):
    with pytest.raises(TypeError) as direct:
        PursuitEvasionEnv(backend=backend, snap_marginn=0.2)
    _check_unexpected_keyword(direct.value, "snap_marginn", allowed)
    assert str(direct.value).startswith(f"backend '{backend}' got an unexpected keyword")
    with pytest.raises(TypeError) as made:
        gym.make(ENV_ID, backend=backend, snap_marginn=0.2)
    _check_unexpected_keyword(made.value, "snap_marginn", allowed)
    with pytest.raises(TypeError) as vec:
        gym.make_vec(ENV_ID, num_envs=2, backend=backend, snap_marginn=0.2)
    _check_unexpected_keyword(vec.value, "snap_marginn", allowed)


def test_several_unknown_keywords_name_the_first_like_python():
    with pytest.raises(UnexpectedKeywordError,
                       match=r"argument 'spead' \(also unknown: 'colour'\); allowed"):
        PursuitEvasionEnv(backend="mujoco", spead=2, colour="red")


def test_a_client_that_drops_refused_options_gets_an_env():
    """The probing loop of option-filtering wrappers: drop what the env refuses, retry."""
    wanted = {"n_pursuers": 3, "seed_offset": 5, "width": 7, "fps": 30}
    dropped = []
    while True:
        try:
            env = gym.make(ENV_ID, **wanted)
            break
        except TypeError as err:
            name = re.search(r"unexpected keyword argument '(\w+)'", str(err)).group(1)
            dropped.append(name)
            del wanted[name]
    assert dropped == ["seed_offset", "fps"]
    assert (env.unwrapped.scenario.n_pursuers, env.unwrapped.scenario.width) == (3, 7)


# ------------------------------------------------------------------- vector autoreset mode
@pytest.mark.parametrize("given, mode", [(None, AutoresetMode.NEXT_STEP),
                                         ("SameStep", AutoresetMode.SAME_STEP),
                                         (AutoresetMode.NEXT_STEP, AutoresetMode.NEXT_STEP)])
def test_vector_env_exposes_autoreset_mode(given, mode):
    kwargs = {} if given is None else {"autoreset_mode": given}
    venv = gym.make_vec(ENV_ID, num_envs=2, **SMALL, **kwargs)
    assert venv.autoreset_mode is mode and venv.metadata["autoreset_mode"] is mode


# ---------------------------------------------------------------------- numpy info values
def _non_numpy(info: dict, prefix: str = "") -> list[str]:
    """Keys (nested dicts included) whose value is not an ndarray or a numpy scalar."""
    bad = []
    for key, value in info.items():
        if isinstance(value, dict):
            bad += _non_numpy(value, f"{prefix}{key}.")
        elif not isinstance(value, (np.ndarray, np.generic)):
            bad.append(f"{prefix}{key}: {type(value).__name__}")
    return bad


@pytest.mark.parametrize("backend", ["grid", "mujoco"])
def test_every_gym_info_value_is_numpy(backend):
    env = gym.make(ENV_ID, backend=backend, **SMALL)
    _, info = env.reset(seed=3)
    infos = [info]
    done = False
    while not done:
        _, _, term, trunc, info = env.step(env.action_space.sample())
        infos.append(info)
        done = term or trunc
    assert [bad for info in infos for bad in _non_numpy(info)] == []
    assert isinstance(infos[-1]["step"], np.integer) and infos[-1]["step"] > 0


@pytest.mark.parametrize("backend, mode", [("grid", "NextStep"), ("grid", "SameStep"),
                                           ("mujoco", "SameStep")])
def test_every_vector_info_value_is_numpy(backend, mode):
    venv = PursuitEvasionVectorEnv(2, backend=backend, autoreset_mode=mode, **SMALL)
    _, infos = venv.reset(seed=5)
    seen = [infos]
    for _ in range(SMALL["max_steps"] + 1):  # past one episode end, through its autoreset
        seen.append(venv.step(venv.action_space.sample())[4])
    assert mode != "SameStep" or any("final_info" in infos for infos in seen)
    assert [bad for infos in seen for bad in _non_numpy(infos)] == []
    venv.close()
