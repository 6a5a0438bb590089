"""Checkpoints, exact resume, load_policy, evaluation and their bad inputs."""

import hashlib
import json
import pathlib
import re
import shutil

import jax
import numpy as np
import pytest
from conftest import error_line

import pi_jax
from pi_jax.cli import main as train_main
from pi_jax.config import ConfigError
from pi_jax.errors import UserError
from pi_jax.evaluate import main as evaluate_main
from pi_jax.experiment import train


def snapshot(run_dir: pathlib.Path) -> dict:
    """Every file of a run directory with its hash: to show nothing was changed."""
    return {
        str(p.relative_to(run_dir)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(run_dir.rglob("*"))
        if p.is_file()
    }


def without_wall_seconds(path: pathlib.Path) -> list[str]:
    return [line.rsplit(",", 1)[0] for line in path.read_text().splitlines()]


@pytest.fixture(scope="module")
def resumed_run(tiny_config, tmp_path_factory):
    """The tiny run stopped after 2 of its 4 updates, then resumed to the end."""
    run_dir = tmp_path_factory.mktemp("resumed") / "run"
    _, stopped = train(tiny_config, run_dir, progress=False, stop_after_updates=2)
    assert stopped["status"] == "interrupted" and stopped["latest_checkpoint"] == 2
    state, summary = train(tiny_config, run_dir, resume=True, progress=False)
    return run_dir, state, summary


def test_interrupt_and_resume_equals_one_go_bitwise(tiny_run, resumed_run):
    one_go_dir, one_go, one_go_summary = tiny_run
    run_dir, resumed, summary = resumed_run
    assert summary["status"] == "completed" and summary["updates"] == 4
    # Same compiled program from the same restored state: bitwise, not just allclose.
    for a, b in zip(jax.tree.leaves(one_go), jax.tree.leaves(resumed)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    # metrics.csv: no duplicate or missing rows, the same numbers.
    assert without_wall_seconds(run_dir / "metrics.csv") == without_wall_seconds(one_go_dir / "metrics.csv")
    # The Table-1 metrics: the same float32 curve, summed on the host in float64 in another order.
    for seed, metrics in one_go_summary["per_seed"].items():
        for name, value in metrics.items():
            assert summary["per_seed"][seed][name] == pytest.approx(value, rel=1e-12)
    assert sorted(int(p.name) for p in (run_dir / "checkpoints").iterdir() if p.name.isdigit()) == [2, 4]


@pytest.mark.parametrize("policy_branch", ["all", "linear", "nonlinear", "lstm"])
def test_load_policy_acts_like_the_trained_network(tiny_run, policy_branch):
    from pi_jax.acting import normalize_observations, weighted_mean
    from pi_jax.policy import branch_weights

    run_dir, state, _ = tiny_run
    policy = pi_jax.load_policy(run_dir, seed=2, branch=policy_branch)
    assert policy.step == 4
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(3, policy.observation_size)).astype(np.float32)
    # Reference: the training state's own params and statistics for seed 2.
    params = jax.tree.map(lambda x: x[1], state.params)
    stats = jax.tree.map(lambda x: x[1], state.obs_stats)
    carry, ref_carry = policy.initial_carry(), policy.module.initial_carry((1,))
    for t in range(3):
        action, carry = policy(obs[t], carry)
        norm = normalize_observations(obs[t][None], stats)
        ref_carry, ref = weighted_mean(
            policy.module,
            params["policy"],
            ref_carry,
            norm[None],
            np.zeros((1, 1), bool),
            branch_weights("pi", policy_branch),
        )
        np.testing.assert_allclose(action, ref[0, 0], rtol=1e-5, atol=1e-6)


def test_pi_branch_actions_sum_to_the_whole_action(tiny_run):
    run_dir, _, _ = tiny_run
    obs = np.random.default_rng(1).normal(size=(5, 4)).astype(np.float32)
    actions = {}
    for branch in ("all", "linear", "nonlinear", "lstm"):
        policy = pi_jax.load_policy(run_dir, seed=1, branch=branch)
        actions[branch], _ = policy.batch(obs, policy.initial_carry(5))
    np.testing.assert_allclose(
        actions["all"], actions["linear"] + actions["nonlinear"] + actions["lstm"], rtol=1e-5, atol=1e-6
    )
    assert np.abs(actions["lstm"]).max() > 0


def test_load_policy_from_one_checkpoint_step(tiny_run, resumed_run):
    resumed_dir, _, _ = resumed_run
    at_2 = pi_jax.load_policy(resumed_dir / "checkpoints" / "2")
    at_4 = pi_jax.load_policy(resumed_dir, step=4)
    assert (at_2.step, at_4.step) == (2, 4)
    diff = jax.tree.map(lambda a, b: float(np.abs(a - b).max()), at_2.params, at_4.params)
    assert max(jax.tree.leaves(diff)) > 0


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"seed": 3}, "seed 3 is not in this run; it has seeds 1 to 2"),
        ({"step": 7}, "no checkpoint for update 7"),
        ({"branch": "integral"}, "branch 'integral' is not available for policy 'pi'"),
    ],
)
def test_load_policy_bad_requests(tiny_run, kwargs, message):
    with pytest.raises(UserError, match=message):
        pi_jax.load_policy(tiny_run[0], **kwargs)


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


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--env", "hopper"], "cannot resume .* with env='hopper': the run was trained with env='inverted_pendulum'"),
        (["--policy", "mlp"], "with policy='mlp'"),
        (["--seeds", "3"], "with seeds=3"),
        (["--set", "lstm_hidden_size=16"], "with lstm_hidden_size=16"),
    ],
)
def test_resume_with_a_contradicting_config_is_refused(copy_of_run, extra, message, capsys):
    before = snapshot(copy_of_run)
    assert re.search(message, error_line(train_main, ["--resume", str(copy_of_run), *extra], capsys))
    assert snapshot(copy_of_run) == before


def test_resume_of_something_that_is_not_a_run(tmp_path, capsys):
    assert "is not a pi_jax run directory" in error_line(train_main, ["--resume", str(tmp_path)], capsys)


def test_resume_without_checkpoints(copy_of_run, capsys):
    shutil.rmtree(copy_of_run / "checkpoints")
    before = snapshot(copy_of_run)
    assert "no checkpoint in" in error_line(train_main, ["--resume", str(copy_of_run)], capsys)
    assert snapshot(copy_of_run) == before


def damage_checkpoint(run_dir: pathlib.Path, update: int, damage: str) -> None:
    """Truncates the biggest file of a checkpoint's train_state, or deletes that item."""
    step_dir = run_dir / "checkpoints" / str(update) / "train_state"
    files = sorted(p for p in step_dir.rglob("*") if p.is_file() and p.stat().st_size > 0)
    biggest = max(files, key=lambda p: p.stat().st_size)
    if damage == "truncate":
        biggest.write_bytes(biggest.read_bytes()[: biggest.stat().st_size // 2])
    else:
        shutil.rmtree(step_dir)


@pytest.mark.parametrize("damage", ["truncate", "delete"])
def test_damaged_checkpoint_is_refused_naming_the_newest_readable_one(copy_of_run, damage, capsys):
    damage_checkpoint(copy_of_run, 4, damage)
    before = snapshot(copy_of_run)
    err = error_line(train_main, ["--resume", str(copy_of_run), "--no-progress"], capsys)
    assert "checkpoints/4 cannot be read" in err
    assert (
        f"the newest readable checkpoint is update 2: continue from it with --resume {copy_of_run} --from-update 2"
        in err
    )
    assert snapshot(copy_of_run) == before


def test_resume_from_an_older_checkpoint_past_a_damaged_one(copy_of_run, tiny_run, capsys):
    damage_checkpoint(copy_of_run, 4, "truncate")
    assert train_main(["--resume", str(copy_of_run), "--from-update", "2", "--no-progress"]) == 0
    assert "moved the checkpoints of updates 4" in capsys.readouterr().out
    # The same run as in one go: metrics cut back to update 2, then trained again.
    one_go_dir, _, one_go_summary = tiny_run
    assert without_wall_seconds(copy_of_run / "metrics.csv") == without_wall_seconds(one_go_dir / "metrics.csv")
    summary = json.loads((copy_of_run / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["latest_checkpoint"] == 4
    for seed, metrics in one_go_summary["per_seed"].items():  # rows after update 2 counted once
        assert summary["per_seed"][seed]["average_reward"] == pytest.approx(metrics["average_reward"], rel=1e-12)
    # The damaged checkpoint is kept aside, not deleted; the new one reads back.
    assert (copy_of_run / "discarded_checkpoints" / "4" / "train_state").is_dir()
    assert pi_jax.load_policy(copy_of_run).step == 4


def test_from_update_needs_resume_and_a_saved_update(copy_of_run, capsys):
    assert "--from-update N needs --resume RUN_DIR" in error_line(train_main, ["--from-update", "2"], capsys)
    assert "no checkpoint for update 3" in error_line(
        train_main, ["--resume", str(copy_of_run), "--from-update", "3"], capsys
    )


def test_evaluate_bad_inputs(copy_of_run, tmp_path, capsys):
    assert "not a pi_jax run directory" in error_line(evaluate_main, [str(tmp_path)], capsys)
    assert "seed 9 is not in this run" in error_line(evaluate_main, [str(copy_of_run), "--seed", "9"], capsys)
    assert "no checkpoint for update 3" in error_line(evaluate_main, [str(copy_of_run), "--step", "3"], capsys)


def test_nan_stops_training_and_keeps_the_last_good_checkpoint(tiny_config, tmp_path, capsys):
    run_dir = tmp_path / "run"
    train(tiny_config, run_dir, progress=False, tensorboard=False, stop_after_updates=2)
    good = snapshot(run_dir / "checkpoints")
    # Resumed with an absurd learning rate, the parameters overflow in the next chunk.
    _, summary = train(tiny_config.replace(learning_rate=1e38), run_dir, resume=True, progress=False, tensorboard=False)
    assert summary["status"] == "diverged"
    assert summary["updates"] == 2 and summary["latest_checkpoint"] == 2
    assert "The last good checkpoint is update 2" in capsys.readouterr().out
    assert snapshot(run_dir / "checkpoints") == good
    assert pi_jax.load_policy(run_dir).step == 2


def test_sigterm_saves_and_the_cli_resumes(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    root = pathlib.Path(__file__).resolve().parent.parent
    run_dir = tmp_path / "run"
    cmd = [
        sys.executable,
        "train.py",
        "--config",
        "tiny",
        "--run-dir",
        str(run_dir),
        "--no-progress",
        "--set",
        "total_steps=64000",
    ]
    proc = subprocess.Popen(
        cmd, cwd=root, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env={**os.environ}
    )
    metrics = run_dir / "metrics.csv"
    deadline = time.time() + 300
    while time.time() < deadline and (not metrics.exists() or len(metrics.read_text().splitlines()) < 3):
        assert proc.poll() is None, proc.stdout.read()
        time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    out, _ = proc.communicate(timeout=300)
    assert proc.returncode == 0, out
    assert "SIGTERM received" in out and f"Resume with: python train.py --resume {run_dir}" in out
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    stopped_at = summary["latest_checkpoint"]
    assert 0 < stopped_at < 1000 and summary["updates"] == stopped_at
    rows = metrics.read_text().splitlines()[1:]
    assert len(rows) == 2 * stopped_at  # two seeds

    # Resume, shortening the run so that it ends soon after the checkpoint.
    steps = (stopped_at + 2) * 64
    done = subprocess.run(
        [sys.executable, "train.py", "--resume", str(run_dir), "--steps", str(steps), "--no-progress"],
        cwd=root,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["updates"] == stopped_at + 2
    updates = [int(line.split(",")[0]) for line in metrics.read_text().splitlines()[1:]]
    assert updates == [u for u in range(1, stopped_at + 3) for _ in range(2)]


@pytest.mark.parametrize("policy_name", ["mlp", "scn", "linear", "nonlinear", "lstm"])
def test_save_then_load_gives_the_same_actions_for_every_policy(tiny_config, tmp_path, policy_name):
    """(`pi` is covered above on a trained run.) Perturbed params and stats, saved and loaded."""
    from pi_jax import checkpoints
    from pi_jax.acting import normalize_observations
    from pi_jax.experiment import build_program, seed_keys

    config = tiny_config.replace(policy=policy_name)
    program = build_program(config)
    state = program.init(seed_keys(config.seeds))
    bump = lambda tree: jax.tree.map(lambda p: p + 0.1 * np.cos(np.arange(p.size).reshape(p.shape)), tree)  # noqa: E731
    state = state.replace(params=bump(state.params), obs_stats=state.obs_stats.replace(mean=state.obs_stats.mean + 0.5))
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "config.yaml").write_text(__import__("yaml").safe_dump(config.to_dict()))
    mngr = checkpoints.manager(run_dir)
    env = program.trainer.env
    checkpoints.save(mngr, state, config, env.observation_size, env.action_size)
    mngr.close()

    policy = pi_jax.load_policy(run_dir, seed=2)
    obs = np.random.default_rng(2).normal(size=(6, env.observation_size)).astype(np.float32)
    actions, _ = policy.batch(obs, policy.initial_carry(6))
    module = program.trainer.policy
    params = jax.tree.map(lambda x: x[1], state.params)
    stats = jax.tree.map(lambda x: x[1], state.obs_stats)
    _, expected = module.apply(
        params["policy"], module.initial_carry((6,)), normalize_observations(obs, stats)[None], np.zeros((1, 6), bool)
    )
    np.testing.assert_allclose(actions, expected[0], rtol=1e-5, atol=1e-6)
    with pytest.raises(ConfigError, match=f"branch 'lstm' is not available for policy '{policy_name}'"):
        pi_jax.load_policy(run_dir, branch="lstm")
