"""``pe-mujoco sweep``: the SPEC format, resume after SIGKILL, Ray equal to local, bad input.

One tiny real sweep (``tests/conftest.py``: Multi-Head DDPG on a small game, two seeds, both
backends) is run once per session with the local executor; the other tests compare with it.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import TINY_SWEEP_SPEC as TINY_SPEC
from conftest import write_tiny_spec as write_spec

from pe_mujoco.commands import cli
from pe_mujoco.config import ConfigError
from pe_mujoco.study.plan import LocalExecutor, make_executor, plan, run_sweep
from pe_mujoco.study.spec import load_spec, parse_spec

ROOT = Path(__file__).resolve().parents[1]
def results(sweep_dir: Path) -> dict[str, dict]:
    """Every result JSON of a sweep, timings removed."""
    out = {}
    for path in sorted((sweep_dir / "results").rglob("*.json")):
        data = json.loads(path.read_text())
        data.pop("timing", None)
        out[str(path.relative_to(sweep_dir))] = data
    return out


@pytest.fixture()
def straight(tiny_sweep) -> Path:
    return tiny_sweep


def test_spec_format_is_the_documented_one(tmp_path):
    spec = load_spec(write_spec(tmp_path))
    assert spec.algos == ("mhddpg",) and spec.seeds == (0, 1) and spec.episodes == 4
    assert spec.heuristics == ("pursuit-only", "equal-weights")
    assert spec.evaluate.backends == ("grid", "mujoco") and spec.evaluate.mujoco_episodes == 2
    keys = [j.key for j in plan(spec)]
    assert "train/mhddpg-paper-s0" in keys and "evaluate/mhddpg-paper-s1/paper-mujoco" in keys
    assert "evaluate/pursuit-only/fast-evaders-grid" in keys and "trace/mhddpg-paper-s1" in keys
    assert keys[-1] == "strip"
    # Shared keys go to every algorithm that has the field; tables to one algorithm.
    both = load_spec(write_spec(tmp_path, TINY_SPEC.replace(
        'algos = ["mhddpg"]', 'algos = ["mhddpg", "dqn"]').replace(
        "[run]", "[hyperparameters.dqn]\nlearning_starts = 32\n[run]")))
    assert both.hyperparameters == {"mhddpg": {"batch_size": 32},
                                    "dqn": {"batch_size": 32, "learning_starts": 32}}
    assert "trace/dqn-paper-s0" not in [j.key for j in plan(both)]
    for name in ("protocol-paper.toml", "protocol-k3.toml"):
        assert load_spec(ROOT / "train" / name).evaluate.backends == ("grid", "mujoco")
    paper = load_spec(ROOT / "train" / "protocol-paper.toml")
    assert len(paper.seeds) == 10 and paper.episodes == 1000
    assert paper.presets_for("paper") == ("paper", "dense-15", "fast-evaders",
                                          "dynamic-obstacles", "static-obstacles")


def test_straight_sweep_writes_one_directory_per_run_and_every_result(straight):
    for run in ("mhddpg-paper-s0", "mhddpg-paper-s1"):
        assert (straight / run / "best.pt").is_file()
        curves = json.loads((straight / "results" / run / "training.json").read_text())
        assert curves["episode"] == [1, 2, 3, 4] and len(curves["eval_success"]) == 2
        for backend in ("grid", "mujoco"):
            ev = json.loads((straight / "results" / run / f"paper-{backend}.json").read_text())
            assert ev["backend"] == backend and ev["checkpoint"] == "best.pt"
            assert len(ev["episode_success"]) == (12 if backend == "grid" else 2)
    physics = json.loads((straight / "results/pursuit-only/paper-mujoco.json").read_text())
    assert physics["backend_options"] == {"conflicts": "physics"}
    assert (straight / "results/strip.png").is_file()
    trace = json.loads((straight / "results/mhddpg-paper-s0/trace.json").read_text())
    assert len(trace["alpha"]) == 60


def test_killed_sweep_resumes_in_plan_order_and_equals_a_straight_one(straight, tmp_path):
    """A sweep killed after its first training resumes what it lacks, and one worker runs
    those jobs in plan order: no job is queued ahead, so a training's evaluations, trace
    and roles run before the next training and a sweep stopped between runs leaves none of
    them trained but unevaluated."""
    spec_file = write_spec(tmp_path)
    out = tmp_path / "sweep"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "pe_mujoco.commands.cli", "sweep",
                             str(spec_file), "--out", str(out), "--workers", "1",
                             "--no-progress"], env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    first = out / "results" / "mhddpg-paper-s0" / "training.json"
    deadline = time.monotonic() + 240
    # Killed within a few ms of the first run's end, long before the next training ends.
    while not first.is_file() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.01)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert first.is_file(), "the first run did not finish in time"
    done_before = {str(p.relative_to(out)) for p in (out / "results").rglob("*.json")}
    spec = load_spec(spec_file)
    finished = {job.key for job in plan(spec) if job.done(out)}
    order = []
    counts = run_sweep(spec, out, LocalExecutor(1), progress=False,
                       on_done=lambda job, _: order.append(job.key))
    assert [key for key in order if key.startswith("train/")] == ["train/mhddpg-paper-s1"]
    assert order == [job.key for job in plan(spec) if job.key not in finished]
    assert order.index("train/mhddpg-paper-s1") > order.index("roles/mhddpg-paper-s0")
    assert counts["skipped"] >= len(done_before)
    assert results(out) == results(straight)


def _ray_sweep(spec_text: str, tmp_path: Path, workers: int) -> Path:
    """The SWEEP_DIR of the SPEC ``spec_text`` run on a local Ray of ``workers`` CPUs."""
    import ray

    os.environ.setdefault("RAY_worker_niceness", "0")  # as the sweep's own local Ray does
    ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False,
             runtime_env={"env_vars": {"PYTHONPATH": str(ROOT)}})
    try:
        run_sweep(load_spec(write_spec(tmp_path, spec_text)), tmp_path / "sweep",
                  make_executor("ray", workers), progress=False)
    finally:
        ray.shutdown()
    return tmp_path / "sweep"


@pytest.mark.slow
def test_ray_executor_gives_the_local_results(straight, tmp_path):
    assert results(_ray_sweep(TINY_SPEC, tmp_path, 2)) == results(straight)


def test_ray_executor_gives_the_local_results_of_a_smaller_sweep(straight, tmp_path):
    """One seed on the grid through a one-CPU Ray: each job's result equals the same job's
    in the straight local sweep (a job's result depends on its own settings only; the strip
    figure, which draws every run, is left out)."""
    small = TINY_SPEC.replace("seeds = [0, 1]", "seeds = [0]").replace(
        'backends = ["grid", "mujoco"]', 'backends = ["grid"]')
    ours = results(_ray_sweep(small, tmp_path, 1))
    ours.pop("results/strip.json")
    assert "results/mhddpg-paper-s0/fast-evaders-grid.json" in ours and len(ours) == 11
    local = results(straight)
    assert ours == {key: local[key] for key in ours}


def test_rerun_of_a_finished_sweep_runs_nothing(straight, tmp_path):
    counts = run_sweep(load_spec(write_spec(tmp_path)), straight, LocalExecutor(1),
                       progress=False)
    assert counts["ran"] == 0 and counts["skipped"] == counts["planned"]


@pytest.mark.parametrize(("edit", "message"), [
    (("episodes = 4", "episodes = 4\nepisods = 3"),
     r"unknown SPEC tiny.toml key\(s\) \['episods'\]"),
    (('algos = ["mhddpg"]', 'algos = ["mhddpg", "sac"]'), "algos entry must be one of"),
    (('scenarios = ["paper"]', 'scenarios = ["papr"]'), "scenarios entry must be one of"),
    (('backends = ["grid", "mujoco"]', 'backends = ["grid", "unity"]'),
     r"\[evaluate\] backends entry must be one of \('grid', 'mujoco'\)"),
    (('presets = ["fast-evaders"]', 'presets = ["dense-16"]'), r"\[evaluate\] presets entry"),
    (("batch_size = 32", "batch_sizes = 32"), r"'batch_sizes' is a field of none"),
    (("eval_every = 2", "eval_every = 2\nseed = 3"), r"unknown \[run\] key\(s\) \['seed'\]"),
    (("seeds = [0, 1]", "seeds = [0, 0]"), "seeds lists a seed twice"),
    (("episodes = 4", "episodes = 0"), "episodes must be >= 1"),
])
def test_bad_spec_is_refused_before_any_run(tmp_path, capsys, edit, message):
    import re

    spec = write_spec(tmp_path, TINY_SPEC.replace(*edit, 1))
    rc = cli.main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--no-progress"])
    assert rc == 2
    assert re.search(message, capsys.readouterr().err)
    assert not (tmp_path / "out").exists()


def test_a_sweep_dir_of_another_spec_is_refused(straight, tmp_path, capsys):
    spec = write_spec(tmp_path, TINY_SPEC.replace("seeds = [0, 1]", "seeds = [0]"))
    rc = cli.main(["sweep", str(spec), "--out", str(straight), "--no-progress"])
    assert rc == 2
    err = capsys.readouterr().err
    assert "holds a different SPEC" in err and "'seeds'" in err
    spec = write_spec(tmp_path, TINY_SPEC.replace("episodes = 4", "episodes = 5", 1))
    assert cli.main(["sweep", str(spec), "--out", str(straight), "--no-progress"]) == 2
    assert "'episodes'" in capsys.readouterr().err


def test_a_spec_may_grow_on_a_saved_sweep(straight, tmp_path):
    from pe_mujoco.study.plan import prepare

    sweep_dir = tmp_path / "copy"
    sweep_dir.mkdir()
    (sweep_dir / "spec.json").write_text((straight / "spec.json").read_text())
    grown = load_spec(write_spec(tmp_path, TINY_SPEC.replace(
        "seeds = [0, 1]\nepisodes = 4\n", "seeds = [0, 1, 2]\nepisodes = 4\n"
        'heuristics = ["pursuit-only", "equal-weights", "encircle"]\n')))
    prepare(grown, sweep_dir)
    saved = json.loads((sweep_dir / "spec.json").read_text())
    assert saved["seeds"] == [0, 1, 2] and "encircle" in saved["heuristics"]
    assert saved == grown.to_dict()
    # Shrinking back is a change, not growth.
    with pytest.raises(ConfigError, match="holds a different SPEC"):
        prepare(load_spec(write_spec(tmp_path)), sweep_dir)


def test_ray_executor_without_ray_says_how_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # what an install without the extra sees
    with pytest.raises(ConfigError, match=r"pip install 'pe-mujoco\[ray\]'"):
        make_executor("ray", 2)
    with pytest.raises(ConfigError, match="--executor must be one of"):
        make_executor("slurm", 2)
    with pytest.raises(ConfigError, match="--ray-address goes with --executor ray"):
        make_executor("local", 2, "10.0.0.1:6379")


def test_spec_without_required_keys_names_them():
    with pytest.raises(ConfigError, match="lacks the key 'seeds'"):
        parse_spec({"algos": ["mhddpg"], "scenarios": ["paper"], "episodes": 1,
                    "evaluate": {}})


def test_workers_end_with_a_killed_sweep(tmp_path):
    """A sweep process killed outright takes its workers with it, so the resumed sweep is
    the only one training its runs."""
    import os
    import signal
    import subprocess
    import time

    script = ("import os, time\n"
              "from pe_mujoco.study.plan import LocalExecutor\n"
              "ex = LocalExecutor(1)\n"
              "print(ex.pool.submit(os.getpid).result(), flush=True)\n"
              "time.sleep(60)\n")
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    worker = int(proc.stdout.readline())
    os.kill(worker, 0)  # alive while the sweep is
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        try:
            os.kill(worker, 0)
        except ProcessLookupError:
            return
        # A dead child stays a zombie until reaped by init; a zombie counts as ended.
        with open(f"/proc/{worker}/stat") as f:
            if f.read().split(") ")[-1].startswith("Z"):
                return
        time.sleep(0.2)
    os.kill(worker, signal.SIGKILL)
    raise AssertionError("the worker outlived its killed sweep")


@pytest.mark.parametrize("spec_file, report_dir", [
    ("protocol-k3.toml", "docs/results/surround-k3"),
    ("protocol-paper.toml", "docs/results/paper"),
    ("ablation.toml", "docs/results/ablation"),  # four presets: not the first one's report
])
def test_the_suggested_report_dir_is_the_committed_one(spec_file, report_dir):
    from pe_mujoco.commands.sweep import report_dir_hint

    root = Path(__file__).resolve().parents[1]
    spec_path = root / "train" / spec_file
    assert report_dir_hint(spec_path, load_spec(spec_path)) == report_dir
    assert (root / report_dir / "README.md").is_file()


def test_workers_0_runs_every_job_in_this_process_and_stops_at_a_failing_one(tmp_path):
    """``--workers 0``: the jobs run in the calling process (the session's tiny sweep is
    built so, and the killed-sweep and Ray tests compare it with worker processes); a
    job that fails ends the sweep with its error, and the caller's torch threads are kept."""
    import torch

    from pe_mujoco.study.plan import InProcessExecutor

    assert isinstance(make_executor("local", 0), InProcessExecutor)
    with pytest.raises(ConfigError, match="--workers 0 .* goes with --executor local"):
        make_executor("ray", 0)
    spec = load_spec(write_spec(tmp_path, TINY_SPEC.replace("seeds = [0, 1]", "seeds = [0]")))
    out = tmp_path / "sweep"
    (out / "results" / "pursuit-only").mkdir(parents=True)
    # A folder where the first job's result file goes: writing it fails.
    (out / "results" / "pursuit-only" / "paper-grid.json").mkdir()
    threads = torch.get_num_threads()
    with pytest.raises(OSError):
        run_sweep(spec, out, make_executor("local", 0), progress=False)
    assert torch.get_num_threads() == threads
