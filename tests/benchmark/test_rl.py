"""The PPO baseline (extra ``mjosc[rl]``): training script smoke test and the comparison with it."""

from __future__ import annotations

import csv
import importlib.util
import json
from pathlib import Path

import pytest

pytest.importorskip("torch", reason="the [rl] extra is not installed (pip install 'mjosc[rl]'): torch missing")
pytest.importorskip("stable_baselines3", reason="the [rl] extra is not installed (pip install 'mjosc[rl]'): "
                                                "stable-baselines3 missing")

from mjosc.benchmark.compare import compare  # noqa: E402

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "train_ppo.py"


def load_script():
    spec = importlib.util.spec_from_file_location("train_ppo", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("ppo")
    code = load_script().main(["--steps", "300", "--envs", "1", "--seed", "5", "--out", str(out), "--quiet"])
    assert code == 0
    return out


def test_training_script_saves_policy_curve_and_seed(trained):
    assert (trained / "ppo_unicycle.zip").stat().st_size > 10_000
    meta = json.loads((trained / "ppo_unicycle.json").read_text())
    assert meta["seed"] == 5 and meta["steps"] == 300 and meta["env"] == "mjosc/Unicycle-v0"
    with open(trained / "ppo_unicycle_curve.csv", newline="") as fh:
        header = next(csv.reader(fh))
    assert header == ["timesteps", "return", "length", "success"]
    assert (trained / "ppo_unicycle_curve.png").stat().st_size > 5_000


def test_comparison_runs_with_the_saved_policy(trained, tmp_path):
    result = compare("mjosc/Unicycle-v0", "oscillating,ppo", starts=2, seed=1, out=tmp_path,
                     env_kwargs={"max_episode_steps": 40}, jobs=1, progress=False,
                     controller_params={"ppo": {"policy": str(trained / "ppo_unicycle.zip")}})
    assert [r["controller"] for r in result["rows"]] == ["oscillating", "oscillating", "ppo", "ppo"]
    ppo_rows = [r for r in result["rows"] if r["controller"] == "ppo"]
    assert all(r["steps"] == 40 and r["peak_v"] <= 5.0 for r in ppo_rows)
    assert "| ppo |" in (tmp_path / "summary.md").read_text()


def test_the_shipped_default_policy_loads_from_any_directory(tmp_path, monkeypatch):
    from mjosc.controllers import make_controller
    from mjosc.controllers.ppo import DEFAULT_POLICY

    monkeypatch.chdir(tmp_path)
    controller = make_controller("ppo")
    # found in the package from any working directory, and named by its package path in results
    assert controller.path == DEFAULT_POLICY and DEFAULT_POLICY.is_file()
    assert controller.params["policy"] == "mjosc/controllers/ppo_unicycle.zip"
