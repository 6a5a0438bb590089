"""python -m pi_jax.evaluate: every branch of a saved pi policy, eval.json, and bad inputs."""

import json
import shutil

import numpy as np
import pytest
from conftest import error_line

from pi_jax.evaluate import main as evaluate_main

pytestmark = pytest.mark.slow  # trains and evaluates the tiny config


def test_evaluate_reports_every_branch_and_writes_eval_json(resumed_run, capsys):
    run_dir, _, _ = resumed_run
    assert evaluate_main([str(run_dir), "--episodes", "2"]) == 0
    report = json.loads((run_dir / "eval.json").read_text())
    assert list(report["branches"]) == ["all", "linear", "nonlinear", "lstm"]
    assert report["seeds"] == [1, 2] and report["checkpoint_update"] == 4
    for result in report["branches"].values():
        assert set(result["per_seed"]) == {"1", "2"}
        assert all(0 < r["mean"] <= 1000 for r in result["per_seed"].values())
        assert result["mean"] == pytest.approx(np.mean([r["mean"] for r in result["per_seed"].values()]))
    assert "lstm" in capsys.readouterr().out


@pytest.fixture
def copy_of_run(resumed_run, tmp_path):
    run_dir = tmp_path / "copy"
    shutil.copytree(resumed_run[0], run_dir)
    return run_dir


def test_evaluate_bad_inputs(copy_of_run, tmp_path, capsys):
    assert "not a pi_jax run directory" in error_line(evaluate_main, [str(tmp_path)], capsys)
    assert "seed 9 is not in this run" in error_line(evaluate_main, [str(copy_of_run), "--seed", "9"], capsys)
    assert "no checkpoint for update 3" in error_line(evaluate_main, [str(copy_of_run), "--step", "3"], capsys)


def test_gymnasium_needs_a_task_gymnasium_has(copy_of_run, capsys):
    message = error_line(evaluate_main, [str(copy_of_run), "--episodes", "1", "--gymnasium"], capsys)
    assert "--gymnasium: the run's task 'brax-inverted_pendulum' has no Gymnasium version here" in message
