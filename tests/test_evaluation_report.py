"""The report's evaluation.md and branches.md: a trained PI's branches alone, as shares of the whole
policy and beside the policies trained alone."""

import json
from types import SimpleNamespace

from pi_jax.analysis.branch_report import write_branches
from pi_jax.analysis.evaluation_report import read_evaluations, write_evaluation


def evaluated_run(tmp_path, name, policy, branches, deterministic=True, gymnasium=None, physics=None):
    """A run directory holding only an eval.json of the given {branch: (mean, std)} (and the
    Gymnasium evaluation's (mean, std), and the physics it names; None: an eval.json from before
    it named one)."""
    run_dir = tmp_path / name
    run_dir.mkdir()
    report = {
        "episodes_per_seed": 10,
        "deterministic": deterministic,
        "branches": {b: {"mean": m, "std": s, "per_seed": {}} for b, (m, s) in branches.items()},
    }
    if physics is not None:
        report["physics"] = physics
    if gymnasium is not None:
        report["gymnasium"] = {"mean": gymnasium[0], "std": gymnasium[1], "per_seed": {}}
    (run_dir / "eval.json").write_text(json.dumps(report))
    return SimpleNamespace(run_dir=run_dir, env="hopper", policy=policy)


def test_branches_of_a_trained_pi_sit_beside_the_policies_trained_alone(tmp_path):
    runs = [
        evaluated_run(tmp_path, "pi", "pi", {"all": (2938.8, 501.9), "linear": (272.1, 49.1), "lstm": (117.06, 70.94)}),
        evaluated_run(tmp_path, "linear", "linear", {"all": (1000.0, 10.0)}),
        SimpleNamespace(run_dir=tmp_path / "not-evaluated", env="hopper", policy="mlp"),
    ]
    path = write_evaluation(read_evaluations(runs), tmp_path)
    lines = path.read_text().splitlines()
    assert lines[0] == "| task | policy | whole policy | linear branch alone | lstm branch alone | episodes per seed |"
    assert lines[2] == "| hopper | pi | 2938.8 ± 501.9 | 272.1 ± 49.1 | 117.1 ± 70.9 | 10 |"
    assert lines[3] == "| hopper | linear | 1000.0 ± 10.0 | – | – | 10 |"
    assert len(lines) == 6 and "(deterministic actions)" in lines[5]


def test_no_evaluation_no_file(tmp_path):
    runs = [SimpleNamespace(run_dir=tmp_path / "x", env="hopper", policy="pi")]
    assert write_evaluation(read_evaluations(runs), tmp_path) is None and not (tmp_path / "evaluation.md").exists()


def test_a_policy_evaluated_in_gymnasium_shows_what_it_keeps_there(tmp_path):
    runs = [
        evaluated_run(tmp_path, "pi", "pi", {"all": (1957.0, 1039.0)}, gymnasium=(2407.69, 853.11)),
        evaluated_run(tmp_path, "mlp", "mlp", {"all": (1764.1, 888.8)}),
        evaluated_run(tmp_path, "reacher", "scn", {"all": (-5.3, 0.7)}, gymnasium=(-4.7, 0.9)),
        evaluated_run(tmp_path, "ant", "lstm", {"all": (1.9, 7.2)}, gymnasium=(13.6, 22.3), physics="mujoco"),
    ]
    lines = write_evaluation(read_evaluations(runs), tmp_path).read_text().splitlines()
    assert "In Gymnasium itself" in lines[9]
    assert lines[11] == "| task | policy | physics | in pi_jax | Gymnasium (C MuJoCo) | kept |"
    assert lines[13:16] == [
        "| hopper | pi | mjx | 1957.0 ± 1039.0 | 2407.7 ± 853.1 | 123% |",
        # A share of a negative return would read backwards (-4.7 over -5.3: "89%" for a better return).
        "| hopper | scn | mjx | -5.3 ± 0.7 | -4.7 ± 0.9 | – |",
        # Nor is a share of a return within its spread of zero worth reading ("706%").
        "| hopper | lstm | mujoco | 1.9 ± 7.2 | 13.6 ± 22.3 | – |",
    ]
    assert (
        lines[17]
        == "kept: the Gymnasium return over pi_jax's, where pi_jax's is positive and above its std over seeds."
    )


RANDOM = {"hopper": 13.0, "reacher": -61.4}


def test_each_branch_keeps_a_share_of_the_whole_policys_gain_over_an_untrained_one(tmp_path):
    runs = [
        evaluated_run(tmp_path, "pi", "pi", {"all": (2013.0, 500.0), "linear": (213.0, 9.0), "lstm": (4013.0, 1.0)}),
        evaluated_run(tmp_path, "flat", "pi[balanced]", {"all": (20.0, 8.0), "linear": (10.0, 1.0)}),
        evaluated_run(tmp_path, "mlp", "mlp", {"all": (1764.1, 888.8)}),
    ]
    runs.append(
        SimpleNamespace(
            **{
                **vars(evaluated_run(tmp_path, "r", "pi", {"all": (-5.0, 0.5), "nonlinear": (-10.0, 1.2)})),
                "env": "reacher",
            }
        )
    )
    lines = write_branches(read_evaluations(runs), tmp_path, RANDOM).read_text().splitlines()
    keeps = " | ".join(f"{b} branch alone keeps" for b in ("linear", "nonlinear", "lstm"))
    assert lines[0] == f"| task | policy | whole policy | {keeps} |"
    assert lines[2:5] == [
        # (213 - 13) / (2013 - 13) = 10%; the LSTM alone doubles the gain: 200%.
        "| hopper | pi | 2013.0 ± 500.0 | 10% | – | 200% |",
        # A gain of 7 within a std of 8 over seeds: no share.
        "| hopper | pi[balanced] | 20.0 ± 8.0 | – | – | – |",
        # Negative returns: (-10 + 61.4) / (-5 + 61.4) = 91%, not a ratio of returns (200%).
        "| reacher | pi | -5.0 ± 0.5 | – | 91% | – |",
    ]
    assert lines[5] == "" and lines[6].startswith("keeps: ") and len(lines) == 7  # no trained-alone policy: no pairs


def test_a_trained_pis_branches_alone_sit_beside_the_same_branches_trained_alone(tmp_path):
    runs = [
        evaluated_run(tmp_path, "pi", "pi", {"all": (2013.0, 500.0), "linear": (213.0, 9.0), "lstm": (40.0, 1.0)}),
        evaluated_run(tmp_path, "wide", "pi[lstm_hidden_size=128]", {"all": (900.0, 1.0), "linear": (1.0, 1.0)}),
        evaluated_run(tmp_path, "linear", "linear", {"all": (1000.0, 10.0)}),
        evaluated_run(tmp_path, "lstm", "lstm", {"all": (1500.0, 20.0)}),
        evaluated_run(tmp_path, "nonlinear", "nonlinear", {"all": (700.0, 30.0)}),  # PI's eval has no nonlinear
    ]
    lines = write_branches(read_evaluations(runs), tmp_path, RANDOM).read_text().splitlines()
    table = lines[lines.index("| task | branch | in the trained PI, alone | trained on its own |") :]
    assert table[2:4] == [
        "| hopper | linear | 213.0 ± 9.0 | 1000.0 ± 10.0 |",
        "| hopper | lstm | 40.0 ± 1.0 | 1500.0 ± 20.0 |",
    ]
    assert table[4] == "" and "trained under the same protocol" in table[5]


def test_no_branch_evaluated_no_branches_file(tmp_path):
    runs = [evaluated_run(tmp_path, "mlp", "mlp", {"all": (1764.1, 888.8)})]
    assert write_branches(read_evaluations(runs), tmp_path, RANDOM) is None and not (tmp_path / "branches.md").exists()
