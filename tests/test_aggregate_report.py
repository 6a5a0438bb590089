"""Aggregates across tasks in the report: normalisation by hand, the tasks that take part, and
the report's aggregate.md on the committed Table-1 results."""

import json
import math
import pathlib

import numpy as np
import pytest
from conftest import ROOT, error_line

from pi_jax.analysis.aggregate_report import normalise, paper_best, score_matrices, shared_cells, write_aggregates
from pi_jax.analysis.curves import POLICY_COLOURS
from pi_jax.analysis.random_scores import read_random_scores, with_new_scores, write_random_scores
from pi_jax.analysis.report import write_report
from pi_jax.analysis.runs import RunCurves
from pi_jax.analysis.tables import paper_table
from pi_jax.errors import UserError

PUBLISHED = {("a", "final_reward", "pi"): 110.0, ("a", "final_reward", "mlp"): 60.0, ("b", "final_reward", "mlp"): 5.0}
RANDOM = {"a": 10.0, "b": -5.0}


def run(env, policy, finals):
    seeds = list(range(1, len(finals) + 1))
    final = dict(zip(seeds, finals))
    empty = np.zeros((len(seeds), 0))
    return RunCurves(pathlib.Path(f"{env}-{policy}"), env, policy, seeds, np.zeros(0), empty, final, final, None, [])


def test_scores_are_normalised_between_the_random_policy_and_the_papers_best():
    assert paper_best(PUBLISHED, "a") == 110.0 and paper_best(PUBLISHED, "c") is None
    assert normalise(60.0, 10.0, 110.0) == 0.5
    runs = [run("a", "pi", [10.0, 110.0, 60.0]), run("a", "mlp", [35.0, 35.0, 35.0]), run("b", "pi", [0.0] * 3)]
    runs.append(run("b", "mlp", [5.0, -5.0, 0.0]))
    matrices = score_matrices(runs, ["pi", "mlp"], RANDOM, PUBLISHED)
    assert matrices.tasks == ["a", "b"] and matrices.notes == []
    np.testing.assert_allclose(matrices.scores["pi"], [[0.0, 0.5], [1.0, 0.5], [0.5, 0.5]])
    np.testing.assert_allclose(matrices.scores["mlp"], [[0.25, 1.0], [0.25, 0.0], [0.25, 0.5]])


def test_a_task_without_every_policy_or_a_random_score_is_left_out_and_said_so():
    runs = [run("a", "pi", [1.0, 2.0]), run("a", "mlp", [1.0, 2.0]), run("b", "pi", [1.0, 2.0])]
    runs += [run("c", "pi", [1.0]), run("c", "mlp", [1.0])]
    matrices = score_matrices(runs, ["pi", "mlp"], RANDOM, PUBLISHED)
    assert matrices.tasks == ["a"]
    assert matrices.notes == [
        "aggregate: b left out (no final reward for mlp)",
        "aggregate: c left out (no random-policy score; python -m pi_jax.random_scores)",
    ]
    nan_seed = run("a", "pi", [math.nan, 50.0])
    assert score_matrices([nan_seed, runs[1]], ["pi", "mlp"], RANDOM, PUBLISHED).scores["pi"].shape == (1, 1)


def test_a_policy_without_every_task_is_left_out_when_that_keeps_more_cells():
    runs = [run(t, p, [1.0, 2.0]) for t in ("a", "b") for p in ("pi", "mlp")] + [run("a", "wide", [1.0, 2.0])]
    matrices = score_matrices(runs, ["pi", "mlp", "wide"], RANDOM, PUBLISHED)  # 2 x 2 cells against 3 x 1
    assert matrices.tasks == ["a", "b"] and list(matrices.scores) == ["pi", "mlp"]
    assert matrices.notes == ["aggregate: wide left out (no final reward on b)"]
    cells = {("a", "pi"), ("a", "mlp"), ("a", "wide"), ("b", "mlp"), ("b", "wide")}
    # leaving pi out would keep 2 x 2 cells against 3 x 1, but pi is the challenger
    assert shared_cells(cells, ["pi", "mlp", "wide"], ["a", "b"], ["pi"]) == (
        ["pi", "mlp", "wide"],
        ["a"],
        ["aggregate: b left out (no final reward for pi)"],
    )
    assert shared_cells(cells, ["pi", "mlp", "wide"], ["a", "b"], ["mlp"])[:2] == (["mlp", "wide"], ["a", "b"])


def test_identical_and_shifted_policies_give_the_known_probabilities(tmp_path):
    rng = np.random.default_rng(0)
    finals = {task: list(rng.uniform(20.0, 100.0, size=5)) for task in ("a", "b")}
    runs = [run(t, p, finals[t]) for t in finals for p in ("pi", "scn")]
    runs += [run(t, "mlp", [f - 200.0 for f in finals[t]]) for t in finals]  # below every other run
    published = PUBLISHED | {("b", "final_reward", "pi"): 100.0}
    scores = tmp_path / "random.csv"
    write_random_scores(
        scores, [{"task": t, "random": r, "std": 0.0, "seeds": 1, "episodes": 1} for t, r in RANDOM.items()]
    )
    result, notes = write_aggregates(
        runs, tmp_path, ["pi", "scn", "mlp"], published, POLICY_COLOURS, read_random_scores(scores), reps=2000
    )
    assert notes == [] and result["tasks"] == ["a", "b"]
    point, low, high = result["improvement"]["pi", "scn"]
    assert point == 0.5 and low < 0.5 < high
    assert result["improvement"]["pi", "mlp"] == (1.0, 1.0, 1.0)
    table = (tmp_path / "aggregate.md").read_text()
    assert "| P(pi > scn) | 0.50 [" in table and "| P(pi > mlp) | 1.00 [1.00, 1.00] |" in table
    assert (tmp_path / "aggregate.png").stat().st_size > 10_000


def test_random_scores_round_trip_and_a_bad_file_is_a_config_error(tmp_path):
    rows = [{"task": "hopper", "random": 14.254, "std": 9.03, "seeds": 5, "episodes": 10}]
    write_random_scores(tmp_path / "r.csv", rows)
    assert read_random_scores(tmp_path / "r.csv") == {"hopper": 14.25}
    with pytest.raises(ValueError, match="cannot read random-policy scores"):
        read_random_scores(tmp_path / "missing.csv")
    tasks = ("hopper", "walker2d", "halfcheetah", "ant", "humanoid", "reacher")
    assert set(read_random_scores()) >= {f"brax-{t}" for t in tasks}


def test_measuring_some_tasks_keeps_the_scores_of_the_others(tmp_path):
    path = tmp_path / "r.csv"
    write_random_scores(
        path, [{"task": t, "random": 1.0, "std": 0.5, "seeds": 5, "episodes": 10} for t in ("brax-hopper", "x")]
    )
    rows = with_new_scores(path, [{"task": "Hopper-v5", "random": 3.0, "std": 1.0, "seeds": 2, "episodes": 4}])
    write_random_scores(path, rows)
    assert read_random_scores(path) == {"Hopper-v5": 3.0, "brax-hopper": 1.0, "x": 1.0}  # Gymnasium's first
    assert path.read_text().splitlines()[-3:] == [
        "Hopper-v5,3.00,1.00,2,4",
        "brax-hopper,1.00,0.50,5,10",
        "x,1.00,0.50,5,10",
    ]


def test_random_scores_takes_the_names_people_write(capsys):
    from pi_jax.random_scores import main

    assert "unknown task 'pong'" in error_line(main, ["--env", "hopper", "pong"], capsys)


def test_report_of_the_committed_hopper_runs_writes_the_aggregates(tmp_path):
    cells = sorted((ROOT / "results" / "table1").glob("brax-hopper-*"))
    assert [c.name for c in cells] == ["brax-hopper-mlp", "brax-hopper-pi", "brax-hopper-scn"]
    result = write_report(cells, tmp_path)
    assert result["aggregates"]["tasks"] == ["brax-hopper"]
    assert set(result["aggregates"]["per_policy"]) == {"pi", "scn", "mlp"}
    random, best = read_random_scores()["brax-hopper"], paper_table()[("hopper", "final_reward", "pi")]
    per_seed = json.loads((ROOT / "results/table1/brax-hopper-pi/summary.json").read_text())["per_seed"]
    expected = np.mean([(s["final_reward"] - random) / (best - random) for s in per_seed.values()])
    assert result["aggregates"]["per_policy"]["pi"]["mean"][0] == pytest.approx(expected)
    assert "| pi | " in (tmp_path / "aggregate.md").read_text()
    with pytest.raises(UserError, match=r"^--improvement: no runs of policy 'lstm' among pi, scn, mlp$"):
        write_report(cells, tmp_path / "again", improvement=["lstm"])
    assert not (tmp_path / "again").exists()  # refused before anything is written


def test_improvement_of_several_challengers_names_each_pair_once(tmp_path):
    finals = {"a": [20.0, 40.0, 60.0], "b": [30.0, 50.0, 70.0]}
    runs = [run(t, p, [f + shift for f in finals[t]]) for t in finals for p, shift in (("pi", 0), ("pi[x]", 100))]
    runs += [run(t, "mlp", [f - 200.0 for f in finals[t]]) for t in finals]
    published = PUBLISHED | {("b", "final_reward", "pi"): 100.0}
    scores = tmp_path / "random.csv"
    write_random_scores(
        scores, [{"task": t, "random": r, "std": 0.0, "seeds": 1, "episodes": 1} for t, r in RANDOM.items()]
    )
    result, _ = write_aggregates(
        runs,
        tmp_path,
        ["pi", "pi[x]", "mlp"],
        published,
        POLICY_COLOURS,
        read_random_scores(scores),
        reps=200,
        challengers=["pi", "pi[x]"],
    )
    assert list(result["improvement"]) == [("pi", "pi[x]"), ("pi", "mlp"), ("pi[x]", "mlp")]
    assert result["improvement"]["pi", "pi[x]"] == (0.0, 0.0, 0.0) and result["improvement"]["pi[x]", "mlp"][0] == 1.0
    assert "| P(pi[x] > mlp) | 1.00 [1.00, 1.00] |" in (tmp_path / "aggregate.md").read_text()


def test_runs_on_different_physics_are_noted_with_the_fewer_named():
    from pi_jax import config as config_lib
    from pi_jax.analysis.runs import physics_notes

    def on(physics, name):
        curves = run("Hopper-v5", "pi", [1.0])
        curves.run_dir = pathlib.Path("results/gym") / name
        curves.config = config_lib.Config(env="Hopper-v5", physics=physics)
        return curves

    assert physics_notes([on("mjx", "a"), on("mjx", "b")]) == []
    assert physics_notes([on("mjx", "a"), on("mujoco", "b"), on("mjx", "c")]) == [
        "runs used different physics: mujoco (gym/b); mjx (the other 2)"
    ]
