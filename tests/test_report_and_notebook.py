"""The report (PNG and Table-1 numbers against metrics.csv by hand) and the notebook, run top to bottom."""

import csv
import json
import os
import pathlib
import shutil

import numpy as np
import pytest
from conftest import error_line

from pi_jax.analysis.report import write_report
from pi_jax.report import main as report_main

ROOT = pathlib.Path(__file__).resolve().parent.parent


def by_hand(run_dir):
    """Average reward per seed: the mean of episode_return over rows that finished episodes."""
    with open(run_dir / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    seeds = sorted({r["seed"] for r in rows})
    return {
        s: np.mean([float(r["episode_return"]) for r in rows if r["seed"] == s and r["episode_return"]]) for s in seeds
    }


@pytest.mark.slow
def test_report_of_two_runs(tiny_run, tmp_path):
    pi_dir = tiny_run[0]
    # A second run of another policy: a copy relabelled as `mlp`, one seed removed and cut short.
    mlp_dir = tmp_path / "mlp"
    shutil.copytree(pi_dir, mlp_dir, ignore=shutil.ignore_patterns("checkpoints", "tensorboard"))
    config_text = (mlp_dir / "config.yaml").read_text().replace("policy: pi", "policy: mlp")
    (mlp_dir / "config.yaml").write_text(config_text)
    lines = (mlp_dir / "metrics.csv").read_text().splitlines()
    kept = [lines[0]] + [row for row in lines[1:] if row.split(",")[2] == "1" and int(row.split(",")[0]) <= 3]
    (mlp_dir / "metrics.csv").write_text("\n".join(kept) + "\n")
    (mlp_dir / "summary.json").unlink()

    result = write_report([pi_dir, mlp_dir], tmp_path / "out")
    assert result["png"].stat().st_size > 10_000
    assert result["header"] == ["task", "average: pi", "average: mlp", "final: pi", "final: mlp"]
    (row,) = result["rows"]
    summary = json.loads((pi_dir / "summary.json").read_text())
    pi_avg = list(by_hand(pi_dir).values())
    assert row[1] == f"{np.mean(pi_avg):.1f} ± {np.std(pi_avg):.1f}"
    finals = [summary["per_seed"][s]["final_reward"] for s in ("1", "2")]
    assert row[3] == f"{np.mean(finals):.1f} ± {np.std(finals):.1f}"
    assert row[2] == f"{by_hand(mlp_dir)['1']:.1f} ± 0.0"
    assert row[4] == ""  # no summary.json: no final reward, and a note says so
    notes = " ".join(result["notes"])
    assert "no rows for seed(s) 2" in notes and "no summary.json" in notes and "unequal length" in notes
    with open(result["csv"], newline="") as f:
        assert list(csv.reader(f))[1] == row


def relabelled(run_dir, out, env, policy, final_rewards):
    """A copy of a run as another task and policy, with the given final reward per seed."""
    shutil.copytree(run_dir, out, ignore=shutil.ignore_patterns("checkpoints", "tensorboard"))
    text = (out / "config.yaml").read_text()
    (out / "config.yaml").write_text(
        text.replace("env: brax-inverted_pendulum", f"env: {env}").replace("policy: pi", f"policy: {policy}")
    )
    summary = json.loads((out / "summary.json").read_text())
    for seed, value in zip(("1", "2"), final_rewards):
        summary["per_seed"][seed]["final_reward"] = value
    (out / "summary.json").write_text(json.dumps(summary))
    return out


@pytest.mark.slow
def test_report_beside_the_paper_marks_where_pi_beats_both(tiny_run, tmp_path):
    finals = {"pi": (3000, 2000), "scn": (2000, 2000), "mlp": (1000, 1500)}
    runs = [relabelled(tiny_run[0], tmp_path / p, "Hopper-v5", p, v) for p, v in finals.items()]
    result = write_report(runs, tmp_path / "out", paper=True)
    assert result["header"] == [
        "task", "average: pi", "average: pi (paper)", "average: scn", "average: scn (paper)",
        "average: mlp", "average: mlp (paper)", "final: pi", "final: pi (paper)", "final: scn",
        "final: scn (paper)", "final: mlp", "final: mlp (paper)",
    ]  # fmt: skip
    (row,) = result["rows"]
    assert row[0] == "Hopper-v5" and row[2:7:2] == ["1961", "1854", "1646"] and row[8:13:2] == ["2274", "2272", "1449"]
    assert row[7:12:2] == ["2500.0 ± 500.0", "2000.0 ± 0.0", "1250.0 ± 250.0"]
    # the average rewards are equal (the same metrics), so PI beats both on the final reward only
    assert result["bold"] == {(0, 7)}
    markdown = result["markdown"].read_text().splitlines()
    # the markdown folds each paper column into the cell before it
    assert markdown[0] == "| task | average: pi | average: scn | average: mlp | final: pi | final: scn | final: mlp |"
    final_cells = ["**2500.0 ± 500.0** (2274)", "2000.0 ± 0.0 (2272)", "1250.0 ± 250.0 (1449) |"]
    assert markdown[2].split(" | ")[4:] == final_cells
    assert result["claims"] == [
        "average reward: PI > SCN on 0 of 1 tasks, mean gain +0% (the paper: 1 of 1, +6%); "
        "PI > MLP on 0 of 1 tasks, mean gain +0% (the paper: 1 of 1, +19%)",
        "final reward: PI > SCN on 1 of 1 tasks, mean gain +25% (the paper: 1 of 1, +0%); "
        "PI > MLP on 1 of 1 tasks, mean gain +100% (the paper: 1 of 1, +57%)",
    ]
    assert write_report(runs, tmp_path / "plain")["header"][4] == "final: pi"


@pytest.mark.slow
def test_report_notes_runs_made_with_different_library_versions(tiny_run, tmp_path):
    from pi_jax.run import versions

    pi_dir = tiny_run[0]
    assert json.loads((pi_dir / "summary.json").read_text())["versions"] == versions.installed()
    other = tmp_path / "other"
    shutil.copytree(pi_dir, other, ignore=shutil.ignore_patterns("checkpoints", "tensorboard"))
    summary = json.loads((other / "summary.json").read_text())
    summary["versions"]["jax"] = "0.10.2"
    (other / "summary.json").write_text(json.dumps(summary))
    notes = write_report([pi_dir, other], tmp_path / "out")["notes"]
    used = sorted(
        [("0.10.2", f"{tmp_path.name}/other"), (versions.installed()["jax"], f"{pi_dir.parent.name}/{pi_dir.name}")]
    )
    (first, _), (second, second_run) = used  # one run each: the first in order is the one counted
    assert f"runs used different library versions: jax {second} ({second_run}); jax {first} (the other 1)" in notes
    assert not any("flax" in n for n in notes)
    assert not any("versions" in n for n in write_report([pi_dir], tmp_path / "same")["notes"])


@pytest.mark.slow
def test_report_cli_bad_dir_and_empty_run(tiny_run, tmp_path, capsys):
    assert "not a pi_jax run directory" in error_line(report_main, [str(tmp_path)], capsys)
    empty = tmp_path / "empty"
    empty.mkdir()
    shutil.copy(tiny_run[0] / "config.yaml", empty)
    (empty / "metrics.csv").write_text((tiny_run[0] / "metrics.csv").read_text().splitlines()[0] + "\n")
    assert report_main([str(empty), "--out", str(tmp_path / "out")]) == 0
    assert "no training episode has finished yet" in capsys.readouterr().out


@pytest.mark.slow
def test_notebook_runs_top_to_bottom(tmp_path):
    import nbclient
    import nbformat

    path = ROOT / "notebooks" / "quickstart.ipynb"
    nb = nbformat.read(path, as_version=4)
    assert all(not cell.get("outputs") for cell in nb.cells if cell.cell_type == "code"), "strip outputs"
    os.environ["PI_JAX_NOTEBOOK_TINY"] = "1"
    os.environ["PI_JAX_NOTEBOOK_RUNS"] = str(tmp_path)
    try:
        nbclient.NotebookClient(
            nb, timeout=900, kernel_name="python3", resources={"metadata": {"path": str(ROOT)}}
        ).execute()
    finally:
        del os.environ["PI_JAX_NOTEBOOK_TINY"], os.environ["PI_JAX_NOTEBOOK_RUNS"]
    text = "\n".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))
    assert "checkpoint at update" in text and "lstm" in text
    assert "Failed to import" not in text  # mujoco-mjx's probe for Warp is silenced
    assert list(tmp_path.glob("notebook-*/report/learning_curves.png"))


def test_curves_are_smoothed_over_a_window_of_env_steps():
    from pi_jax.analysis.curves import smoothed

    steps = np.array([0.0, 10, 20, 30, 40])
    # each point: the mean of the finite values within +-10 env steps
    np.testing.assert_allclose(smoothed(steps, [0, 0, 10, 10, np.nan], 20), [0, 10 / 3, 20 / 3, 10, 10])
    np.testing.assert_array_equal(smoothed(steps, [0, 0, 10, 10, np.nan], 0), [0, 0, 10, 10, np.nan])
    # before a seed's first finished episode there is nothing to average
    np.testing.assert_array_equal(smoothed(steps[:3], [np.nan, np.nan, 5], 20), [np.nan, 5, 5])


@pytest.mark.slow
def test_report_smoothing_window_is_set_by_smooth(tiny_run, tmp_path, capsys):
    run = tiny_run[0]
    default = write_report([run], tmp_path / "a")["smoothing_window"]
    assert default == 6.4  # 1/40 of the longest run (256 env steps per seed)
    assert report_main([str(run), "--out", str(tmp_path / "b"), "--smooth", "1e2"]) == 0
    assert report_main([str(run), "--out", str(tmp_path / "c"), "--smooth", "0"]) == 0
    assert write_report([run], tmp_path / "d", smooth=0)["smoothing_window"] == 0
    assert report_main([str(run), "--out", str(tmp_path / "e"), "--band", "iqm"]) == 0
    assert (tmp_path / "e" / "learning_curves.png").stat().st_size > 10_000
    capsys.readouterr()
    assert "--smooth expects a whole number of env steps" in error_line(
        report_main, [str(run), "--smooth", "x"], capsys
    )


@pytest.mark.slow
def test_report_refreshes_the_blocks_of_every_readme_given(tiny_run, tmp_path, capsys):
    """`--readme` may be given once per document; each gets the new table in its own blocks."""
    out = tmp_path / "report"
    front = tmp_path / "README.md"
    front.write_text("<!-- generated from report/table1.md -->\nold\n<!-- end generated -->\n")
    page = tmp_path / "docs" / "results.md"
    page.parent.mkdir()
    page.write_text("Text.\n<!-- generated from ../report/table1.md -->\nold\n<!-- end generated -->\n")
    assert report_main([str(tiny_run[0]), "--out", str(out), "--readme", str(front), "--readme", str(page)]) == 0
    table = (out / "table1.md").read_text()
    assert front.read_text() == f"<!-- generated from report/table1.md -->\n{table}<!-- end generated -->\n"
    assert page.read_text().endswith(f"\n{table}<!-- end generated -->\n")
    assert f"refreshed in {page}: ../report/table1.md" in capsys.readouterr().out
    assert "--readme: no such file" in error_line(report_main, [str(tiny_run[0]), "--readme", "nowhere.md"], capsys)
