"""Budget curves: entries equal but for their training episodes, read from Table 3."""

from __future__ import annotations

import tomllib

from pe_mujoco.report.budget import (
    budget_curves,
    budget_figure,
    budget_markdown,
    budget_summary,
)
from pe_mujoco.report.data import Study
from pe_mujoco.report.stats import seed_summary
from pe_mujoco.study.spec import parse_spec

SPEC = """
algos = ["mh", "mh-4k", "mh-2k", "mh-ent", "ppo"]
scenarios = ["surround-k3"]
seeds = [0, 1]
episodes = 1000

[evaluate]
presets = []
backends = ["grid"]
episodes = 10

[variants.mh]
algo = "mhddpg"
scenario = { memory = true }

[variants.mh-2k]
algo = "mhddpg"
scenario = { memory = true }
episodes = 2000

[variants.mh-4k]
algo = "mhddpg"
scenario = { memory = true }
episodes = 4000

[variants.mh-ent]
algo = "mhddpg"
scenario = { memory = true }
hyperparameters = { head_entropy = 0.01 }
episodes = 2000
"""


def _study() -> Study:
    return Study(spec=parse_spec(tomllib.loads(SPEC)).to_dict(), evaluations=[])


def test_entries_equal_but_for_episodes_form_one_curve_by_budget():
    assert budget_curves(_study()) == [[("mh", 1000), ("mh-2k", 2000), ("mh-4k", 4000)]]


def test_each_point_is_the_entrys_table3_success(tmp_path):
    values = {"mh": [0.2, 0.4], "mh-2k": [0.5, 0.7], "mh-4k": [0.9, 0.9],
              "mh-ent": [0.1, 0.1], "ppo": [0.0, 0.0]}
    table3 = {k: {"success": seed_summary(v)} for k, v in values.items()}
    (curve,) = budget_summary(_study(), table3)
    assert curve["entries"] == ["mh", "mh-2k", "mh-4k"]
    assert [p["episodes"] for p in curve["points"]] == [1000, 2000, 4000]
    assert [round(p["mean"], 6) for p in curve["points"]] == [0.3, 0.6, 0.9]
    lines = budget_markdown([curve], {"mh": "six heads"}, "surround-k3")
    assert "| six heads | 2,000 | 2 | 60.0 ± 14.1 |" in lines
    assert "![Success against training episodes, surround-k3]" \
           "(figures/budget-surround-k3.png)" in lines
    budget_figure([curve], {"mh": "six heads"}, tmp_path / "budget.png")
    assert (tmp_path / "budget.png").stat().st_size > 1000


def test_a_spec_without_such_entries_has_no_curve():
    data = tomllib.loads(SPEC)
    data["algos"] = ["mh", "mh-ent", "ppo"]
    for budget in ("mh-2k", "mh-4k"):
        del data["variants"][budget]
    study = Study(spec=parse_spec(data).to_dict(), evaluations=[])
    assert budget_curves(study) == [] and budget_summary(study, {}) is None
