"""The arenas of a batch stepped on several threads (DESIGN §5, option ``threads``).

MuJoCo releases the GIL inside ``mj_step`` and the compiled helpers the modes call are
``nogil``, so threads that step different arenas run on different cores. One env's grid step
reads and writes only that env's rows, its own ``MjModel``/``MjData`` and its own random
stream, so the results do not depend on which thread ran which env, nor in what order.
"""

from __future__ import annotations

import os
import queue
import threading
import weakref
from collections.abc import Callable, Iterable, Iterator


def available_cores() -> int:
    """Cores this process may run on (its affinity mask where the OS has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # no affinity masks (macOS, Windows)
        return os.cpu_count() or 1


def thread_count(threads: int, num_envs: int) -> int:
    """Threads for ``num_envs`` arenas: ``threads`` (0 = one per core), at most one per env."""
    wanted = available_cores() if threads == 0 else threads
    return max(1, min(wanted, num_envs))


class EnvPool:
    """Runs a per-env function over a set of envs on ``n_threads`` threads.

    The calling thread is one of them; the others are persistent workers (started on first
    use, stopped by ``close`` or when the pool is collected). A call hands each worker the
    same iterator over the envs, and every thread takes the next env from it as soon as it
    is done with the last: one hand-over per worker per call rather than a task per env, and
    a thread that starts late or shares its core with another process takes fewer envs
    instead of holding the others up. (Taking an item from a list iterator is atomic under
    the GIL.)
    """

    def __init__(self, n_threads: int):
        self.n_threads = n_threads
        self._inboxes: list[queue.SimpleQueue] = []
        self._results: queue.SimpleQueue = queue.SimpleQueue()
        self._stop = weakref.finalize(self, _stop_workers, self._inboxes)

    def run(self, step_env: Callable[[int], None], envs: Iterable[int]) -> None:
        """``step_env(b)`` for every ``b`` of ``envs``; returns once all threads are done.

        A thread that raises stops taking envs, the others go on; the first error is
        raised here once every thread has stopped, so no arena is still moving when the
        caller reads them.
        """
        envs = [int(b) for b in envs]
        n = min(self.n_threads, len(envs))
        if n <= 1:
            for b in envs:
                step_env(b)
            return
        if not self._inboxes:
            self._start_workers()
        shared = iter(envs)
        for w in range(n - 1):
            self._inboxes[w].put((step_env, shared))
        errors = []
        try:
            _take_envs(step_env, shared)
        except BaseException as error:
            errors.append(error)
        finally:
            for _ in range(n - 1):
                error = self._results.get()
                if error is not None:
                    errors.append(error)
        if errors:
            raise errors[0]

    def close(self) -> None:
        """Stop the workers (the pool starts new ones if it is used again)."""
        self._stop()
        self._inboxes = []
        self._stop = weakref.finalize(self, _stop_workers, self._inboxes)

    def _start_workers(self) -> None:
        for w in range(1, self.n_threads):
            inbox: queue.SimpleQueue = queue.SimpleQueue()
            # The worker holds no reference to the pool, so dropping the pool stops it.
            threading.Thread(target=_work, args=(inbox, self._results), daemon=True,
                             name=f"pe-mujoco-arena-{w}").start()
            self._inboxes.append(inbox)


def _work(inbox: queue.SimpleQueue, results: queue.SimpleQueue) -> None:
    while (task := inbox.get()) is not None:
        step_env, envs = task
        try:
            _take_envs(step_env, envs)
        except BaseException as error:  # handed to the caller, which raises it
            results.put(error)
        else:
            results.put(None)
        del task, step_env  # no hold on the env's closure while idle


def _stop_workers(inboxes: list[queue.SimpleQueue]) -> None:
    for inbox in inboxes:
        inbox.put(None)


def _take_envs(step_env: Callable[[int], None], envs: Iterator[int]) -> None:
    for b in envs:
        step_env(b)
