"""Arenas of a batch on several threads (option ``threads``): the same results as one thread,
bit for bit, in both conflict modes; bad values named."""

from __future__ import annotations

import threading

import gymnasium
import numpy as np
import pytest

import pe_mujoco.envs  # noqa: F401  (registers the env id)
from pe_mujoco.config import ConfigError, make_scenario
from pe_mujoco.envs.registration import ENV_ID
from pe_mujoco.physics.backend import MujocoBackend
from pe_mujoco.physics.config import PhysicsConfig
from pe_mujoco.physics.parallel import EnvPool, available_cores

STEPS = 70
# Short episodes, so that runs cross captures, episode ends and resets; the crowded and the
# moving-obstacle scenarios make the bodies collide.
SCENARIOS = {
    "paper": make_scenario("paper", width=10, height=10, max_steps=25),
    "obstacles": make_scenario("paper", n_pursuers=12, n_static_obstacles=12,
                               n_dynamic_obstacles=4, width=10, height=10, max_steps=25),
    "fast-evaders": make_scenario("fast-evaders", width=10, height=10, max_steps=25),
}


def _play(sc, num_envs: int, conflicts: str, threads: int, seed: int = 3) -> dict:
    """``STEPS`` grid steps of random actions (finished envs reset, left out of the next
    step as the vector front does); every output and the final body state, recorded."""
    backend = MujocoBackend(sc, num_envs, conflicts=conflicts, threads=threads)
    backend.reset(seeds=[seed + b for b in range(num_envs)])
    rng = np.random.default_rng(seed)
    record: dict[str, list] = {key: [] for key in (
        "cells", "pursuers", "evaders", "alive", "occ", "rewards", "invalid", "captured",
        "trace", "terminated", "truncated", "qpos", "dynamic")}
    active = np.ones(num_envs, np.bool_)
    for _ in range(STEPS):
        out = backend.step(rng.integers(0, 5, size=(num_envs, sc.n_pursuers)), active)
        for key, value in (("cells", backend.cells), ("pursuers", backend.pursuers),
                           ("evaders", backend.evaders), ("alive", backend.alive),
                           ("occ", backend.occ), ("rewards", out.rewards),
                           ("invalid", out.invalid), ("captured", out.captured_phase),
                           ("trace", out.evader_trace), ("terminated", out.terminated),
                           ("truncated", out.truncated),
                           ("dynamic", backend.game.dynamic_obstacles)):
            record[key].append(np.copy(value))
        record["qpos"].append(np.stack([a.data.qpos.copy() for a in backend.arenas]))
        done = np.flatnonzero(out.terminated | out.truncated)
        active = np.ones(num_envs, np.bool_)
        if len(done):
            backend.reset(envs=done)
            active[done] = False
    diag = backend.diagnostics()
    record["diagnostics"] = [diag[key] for key in sorted(diag)]
    record["episodes"] = [int(backend.game.ended.sum())]
    backend.close()
    return record


@pytest.mark.parametrize("conflicts", ["reserve", "physics"])
@pytest.mark.parametrize("scenario", list(SCENARIOS))
@pytest.mark.parametrize("num_envs", [1, 3, 8])
def test_threads_give_bit_identical_results(scenario, conflicts, num_envs):
    sc = SCENARIOS[scenario]
    serial = _play(sc, num_envs, conflicts, threads=1)
    assert sum(r.sum() for r in serial["terminated"] + serial["truncated"]) >= num_envs
    assert any(c.any() for c in serial["captured"])
    if scenario == "obstacles":
        assert not np.array_equal(serial["dynamic"][0], serial["dynamic"][-1])
    for threads in (2, 0):
        threaded = _play(sc, num_envs, conflicts, threads=threads)
        for key, values in serial.items():
            for t, (want, got) in enumerate(zip(values, threaded[key], strict=True)):
                np.testing.assert_array_equal(
                    got, want, err_msg=f"{scenario} {conflicts} B={num_envs} "
                                       f"threads={threads}: {key} at step {t}")


def test_thread_count_is_the_option_capped_at_the_envs():
    sc = make_scenario("paper")
    assert MujocoBackend(sc, 1).threads == 1
    assert MujocoBackend(sc, 3, threads=8).threads == 3
    assert MujocoBackend(sc, 4, threads=2).threads == 2
    assert MujocoBackend(sc, 4, threads=1).threads == 1
    assert MujocoBackend(sc, 64).threads == min(available_cores(), 64)


@pytest.mark.parametrize("value", [-1, -8, 1.5, 2.0, "2", True, False, None])
def test_bad_threads_names_the_field(value):
    with pytest.raises(ConfigError, match="threads"):
        PhysicsConfig(threads=value)
    with pytest.raises(ConfigError, match="threads"):
        MujocoBackend(make_scenario("paper"), 2, threads=value)
    with pytest.raises(ConfigError, match="threads"):
        gymnasium.make(ENV_ID, backend="mujoco", threads=value)


def test_pool_runs_every_env_once_on_threads_at_the_same_time():
    pool = EnvPool(3)
    seen: list[tuple[int, int]] = []
    lock = threading.Lock()

    def step_env(b: int) -> None:
        with lock:
            seen.append((b, threading.get_ident()))
        if not getattr(first, "done", False):
            first.done = True
            # Passes only once three threads each hold an env at the same time.
            meeting.wait(timeout=60)

    for _ in range(2):  # the workers persist from one call to the next
        seen.clear()
        meeting = threading.Barrier(3)
        first = threading.local()
        pool.run(step_env, np.array([4, 0, 9, 2, 7, 5, 1]))
        assert not meeting.broken
        assert sorted(b for b, _ in seen) == [0, 1, 2, 4, 5, 7, 9]
        assert len({ident for _, ident in seen}) == 3
        assert threading.get_ident() in {ident for _, ident in seen}
    pool.close()


def test_pool_raises_an_error_once_every_thread_has_stopped():
    pool = EnvPool(2)
    done = []

    def step_env(b: int) -> None:
        if b == 5:
            raise RuntimeError("env 5 failed")
        done.append(b)

    # The thread that fails stops; the other takes the remaining envs.
    with pytest.raises(RuntimeError, match="env 5 failed"):
        pool.run(step_env, range(8))
    assert sorted(done) == [0, 1, 2, 3, 4, 6, 7]
    done.clear()
    pool.run(step_env, [0, 1, 2, 3])  # the pool still works
    assert sorted(done) == [0, 1, 2, 3]
    pool.close()


def _arena_threads() -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.name.startswith("pe-mujoco-arena")]


def test_workers_stop_when_the_backend_is_closed_or_dropped():
    import gc

    before = set(_arena_threads())
    sc = make_scenario("paper")
    for finish in ("close", "drop"):
        backend = MujocoBackend(sc, 4, threads=3)
        backend.reset(seeds=[0, 1, 2, 3])
        backend.step(np.full((4, sc.n_pursuers), 4))
        started = set(_arena_threads()) - before
        assert len(started) == 2
        if finish == "close":
            backend.close()
        del backend
        gc.collect()
        for thread in started:
            thread.join(timeout=30)
            assert not thread.is_alive()


def test_a_filmed_batch_steps_in_the_calling_thread():
    """Frames render from the hook, and GL contexts belong to the thread that made them."""
    backend = MujocoBackend(make_scenario("paper"), 4, threads=2, conflicts="physics")
    backend.reset(seeds=[0, 1, 2, 3])
    callers = []
    backend.set_frame_hook(lambda: callers.append(threading.get_ident()), 5, env_index=2)
    backend.step(np.zeros((4, 10), np.int64))
    assert len(callers) == 4 and set(callers) == {threading.get_ident()}
    backend.set_frame_hook(None, env_index=2)
    assert not backend._filmed
    backend.close()
