"""The report's evaluation.md: a trained PI's branches alone beside policies trained alone."""

import json
from types import SimpleNamespace

from pi_jax.analysis.evaluation_report import write_evaluation


def evaluated_run(tmp_path, name, policy, branches, deterministic=True):
    """A run directory holding only an eval.json of the given {branch: (mean, std)}."""
    run_dir = tmp_path / name
    run_dir.mkdir()
    report = {
        "episodes_per_seed": 10,
        "deterministic": deterministic,
        "branches": {b: {"mean": m, "std": s, "per_seed": {}} for b, (m, s) in branches.items()},
    }
    (run_dir / "eval.json").write_text(json.dumps(report))
    return SimpleNamespace(run_dir=run_dir, env="hopper", policy=policy)


def test_branches_of_a_trained_pi_sit_beside_the_policies_trained_alone(tmp_path):
    runs = [
        evaluated_run(tmp_path, "pi", "pi", {"all": (2938.8, 501.9), "linear": (272.1, 49.1), "lstm": (117.06, 70.94)}),
        evaluated_run(tmp_path, "linear", "linear", {"all": (1000.0, 10.0)}),
        SimpleNamespace(run_dir=tmp_path / "not-evaluated", env="hopper", policy="mlp"),
    ]
    path = write_evaluation(runs, tmp_path)
    lines = path.read_text().splitlines()
    assert lines[0] == "| task | policy | whole policy | linear branch alone | lstm branch alone | episodes per seed |"
    assert lines[2] == "| hopper | pi | 2938.8 ± 501.9 | 272.1 ± 49.1 | 117.1 ± 70.9 | 10 |"
    assert lines[3] == "| hopper | linear | 1000.0 ± 10.0 | – | – | 10 |"
    assert len(lines) == 6 and "(deterministic actions)" in lines[5]


def test_no_evaluation_no_file(tmp_path):
    runs = [SimpleNamespace(run_dir=tmp_path / "x", env="hopper", policy="pi")]
    assert write_evaluation(runs, tmp_path) is None and not (tmp_path / "evaluation.md").exists()
