"""python -m pi_jax.sweep: cells are ordinary runs; the same command again skips, resumes or refuses.

The runs go through submitit's local executor for real: each cell is a `train.py` and an
`evaluate` subprocess of the tiny preset (the persistent XLA cache makes their compiles cheap
after the first).
"""

import os
import pathlib

import pytest
from conftest import error_line, run_sweep, write_sweep

from pi_jax import config as config_lib
from pi_jax import train as train_command
from pi_jax.config import ConfigError
from pi_jax.jobs.grid import load_sweep
from pi_jax.jobs.status import cell_status, next_step, status_table
from pi_jax.run.directory import CHECKPOINT_DIR, exclusive, holder, read_metrics, saved_updates
from pi_jax.run.watchdog import Watchdog
from pi_jax.sweep import main

ROOT = pathlib.Path(__file__).resolve().parent.parent


sweep = run_sweep


# ------------------------------------------------------------------ sweep files, no training


@pytest.mark.parametrize(
    "spec, message",
    [
        ({"out": "x", "grid": {"policy": ["pi"]}, "seed": 3}, "unknown key 'seed' in sweep file"),
        ({"grid": {"policy": ["pi"]}}, "has no 'out'"),
        ({"out": "x", "grid": {"polcy": ["pi"]}}, "unknown config key 'polcy' in the sweep grid"),
        ({"out": "x", "grid": {"seeds": [1, 2]}}, "give seeds and steps at the top of the sweep file"),
        ({"out": "x", "grid": {"policy": ["pi", "gru"]}}, "sweep cell {'policy': 'gru'}: unknown policy 'gru'"),
        ({"out": "x", "grid": [{"policy": ["pi"]}, {"policy": ["pi", "mlp"]}]}, "lists cell 'Hopper-v5-pi' twice"),
        ({"out": "x", "steps": "1e-3", "grid": {"policy": ["pi"]}}, "--steps expects a whole number"),
    ],
)
def test_bad_sweep_files_exit_2_with_one_line(spec, message, tmp_path, capsys):
    path = write_sweep(tmp_path / "bad.yaml", **spec)
    assert message in error_line(main, [str(path), "--dry-run"], capsys)


def test_missing_sweep_file_names_the_known_ones(capsys):
    assert "no such file (sweeps in configs/sweeps: " in error_line(main, ["no_such_sweep", "--status"], capsys)


def test_a_union_of_grids_names_every_varied_key_and_each_command_rebuilds_its_config(tmp_path):
    path = write_sweep(
        tmp_path / "ablations.yaml",
        base="paper",
        out=str(tmp_path / "out"),
        seeds=3,
        steps="1e5",
        set={"num_envs": 64},
        grid=[
            {"env": ["hopper"], "policy": ["linear", "lstm"]},
            {"env": ["hopper"], "policy": ["pi"], "lstm_hidden_size": [128]},
            {"env": ["brax-swimmer"], "nonlinear_hidden_sizes": [[32, 32]]},
        ],
    )
    cells = load_sweep(str(path)).cells
    assert [c.name for c in cells] == [
        "hopper-linear",  # named as the sweep file writes the task
        "hopper-lstm",
        "hopper-pi-lstm_hidden_size=128",
        "brax-swimmer-pi-nonlinear_hidden_sizes=32,32",
    ]
    for cell in cells:
        assert cell.run_dir == tmp_path / "out" / cell.name
        # what the cell runs is what train.py makes of the cell's command line
        args = train_command.build_parser().parse_args(cell.train_args())
        assert config_lib.as_run(train_command.config_from_args(args)) == cell.config
        assert pathlib.Path(args.run_dir) == cell.run_dir
    assert cells[2].config.lstm_hidden_size == 128 and cells[2].config.num_envs == 64
    assert cells[3].config.backend == "generalized"  # as the run directory will record it
    assert {c.config.seeds for c in cells} == {3} and {c.config.total_steps for c in cells} == {100_000}


def test_first_seed_makes_each_cell_a_part_in_its_own_folder():
    cells = load_sweep("gym", seeds=2, first_seed=3).cells
    cell = next(c for c in cells if c.name == "Ant-v5-pi")
    assert cell.run_dir == pathlib.Path("results/gym/parts/seeds-3-4/Ant-v5-pi")
    assert cell.config.seed_numbers == [3, 4]
    args = train_command.build_parser().parse_args(cell.train_args())
    assert config_lib.as_run(train_command.config_from_args(args)) == cell.config
    elsewhere = load_sweep("gym", out="/tmp/parts", seeds=1, first_seed=5).cells[0]  # --out: where it says
    assert elsewhere.run_dir == pathlib.Path("/tmp/parts/Hopper-v5-pi") and elsewhere.config.seed_numbers == [5]


def test_status_says_when_an_interrupted_cell_has_no_checkpoint_to_continue_from(tmp_path):
    """A clone of committed results holds a cell's metrics but not its checkpoints: its progress
    is not kept, and the status table says so instead of showing it as resumable."""
    cell = load_sweep("tiny", out=str(tmp_path)).cells[0]
    cell.run_dir.mkdir(parents=True)
    (cell.run_dir / "metrics.csv").write_text("update,env_steps,seed,episode_return\n1,64,1,3.5\n")
    row = next(line for line in status_table([cell]).splitlines() if line.startswith(cell.name))
    assert row.split()[1:6] == ["interrupted", "(no", "checkpoint:", "restarts)", "64/256"]
    assert next_step(cell, cell_status(cell)) == "restart"

    (cell.run_dir / CHECKPOINT_DIR / "1").mkdir(parents=True)
    row = next(line for line in status_table([cell]).splitlines() if line.startswith(cell.name))
    assert row.split()[1:3] == ["interrupted", "64/256"]
    assert next_step(cell, cell_status(cell)) == "resume"


def test_status_gives_each_cells_rate_and_the_eta_of_the_rest(tmp_path):
    """Half of the first cell (Hopper-v5-pi, 10 seeds) done in 1000 s: 10,004 env steps/s. Its
    other half takes 1000 s more, and each other Hopper-v5 cell 2000 s at that rate (its task's);
    the cells of tasks not yet run are left out of the ETA, and said to be."""
    cells = load_sweep("table1_mujoco", out=str(tmp_path)).cells
    first = cells[0]
    first.run_dir.mkdir(parents=True)
    half = first.config.env_steps_per_seed // 2
    (first.run_dir / "metrics.csv").write_text(
        "update,env_steps,seed,episode_return,wall_seconds\n" + f"489,{half},1,1500.0,1000.0\n"
    )
    lines = status_table(cells).splitlines()
    row = next(line for line in lines if line.startswith("Hopper-v5-pi "))
    assert row.split()[-3:] == ["17", "min", "10,004"]
    assert lines[-1] == (
        "wall time so far 17 min; ETA 1 h 57 min for the 4 of 28 cells to go with a rate measured "
        "(24 on tasks not yet run: not counted)"
    )


def test_the_shipped_sweeps_are_the_papers_table_and_ablations():
    table = load_sweep("table1").cells  # the committed campaign, on brax's tasks
    assert [c.name for c in table[:3]] == ["brax-hopper-pi", "brax-hopper-scn", "brax-hopper-mlp"]
    assert {c.config.env for c in table} == {f"brax-{t}" for t in config_lib.PAPER_TASKS}
    assert len(table) == 21
    gym = load_sweep("gym").cells  # the same table on the paper's tasks as Gymnasium defines them
    assert [c.name for c in gym[:3]] == ["Hopper-v5-pi", "Hopper-v5-scn", "Hopper-v5-mlp"]
    assert gym[0].evaluate_args()[1:] == ["--gymnasium"] and table[0].evaluate_args()[1:] == []
    assert {c.config.env for c in gym} == set(config_lib.GYMNASIUM_TASKS) and len(gym) == 21
    assert {c.config.env for c in gym[:9]} == {"Hopper-v5", "Walker2d-v5", "HalfCheetah-v5"}  # the main ones first
    balanced = load_sweep("balanced").cells  # PI (its LSTM alone, wider, deeper) again, under the balanced preset
    assert {(c.config.policy, c.config.lstm_learning_rate_scale) for c in balanced} == {("pi", 0.3), ("lstm", 0.3)}
    assert len(balanced) == 13 and {c.config.env for c in balanced} == set(config_lib.GYMNASIUM_TASKS)
    assert {c.name for c in balanced[9:]} == {
        f"{task}-pi-{change}"
        for task in ("Hopper-v5", "Walker2d-v5")
        for change in ("lstm_hidden_size=128", "lstm_layers=2")
    }
    gym_ablations = {c.name: c.config for c in load_sweep("gym_ablations").cells}  # the paper preset's, on Gymnasium
    assert len(gym_ablations) == 18 and {c.env for c in gym_ablations.values()} == {
        "Hopper-v5",
        "Walker2d-v5",
        "HalfCheetah-v5",
    }
    assert gym_ablations["Walker2d-v5-pi-lstm_hidden_size=128"].lstm_hidden_size == 128
    lstm_alone = gym_ablations["Hopper-v5-lstm"].replace(physics=None)  # the sweep resolves the machine's physics
    assert lstm_alone == config_lib.load("paper").replace(env="Hopper-v5", policy="lstm")
    paper = config_lib.load("paper")
    for cell in table:
        assert cell.config.seeds == 5 and cell.config.total_steps == 2_000_000
        assert cell.config.replace(env=paper.env, policy=paper.policy, backend=paper.backend) == paper
    ablations = {c.name: c.config for c in load_sweep("ablations").cells}
    assert {
        "brax-hopper-linear",
        "brax-hopper-nonlinear",
        "brax-hopper-lstm",
        "brax-hopper-pi-lstm_hidden_size=128",
        "brax-hopper-pi-lstm_layers=2",
    } <= set(ablations)
    assert ablations["brax-hopper-pi-lstm_layers=2"].lstm_layers == 2


def test_cells_selects_by_pattern_in_the_sweeps_order(capsys):
    main(["gym", "--cells", "Walker2d-v5-mlp", "Hopper-v5-*", "--status"])
    table = capsys.readouterr().out.splitlines()  # a header, a row per cell, a blank line, counts, ETA
    names = [row.split()[0] for row in table[1:-3]]
    assert names == ["Hopper-v5-pi", "Hopper-v5-scn", "Hopper-v5-mlp", "Walker2d-v5-mlp"]


def test_cells_that_match_no_cell_exit_2_naming_the_cells(capsys):
    message = error_line(main, ["gym", "--cells", "Hoper-v5-pi", "--dry-run"], capsys)
    assert "--cells 'Hoper-v5-pi' matches none of the sweep's cells: Hopper-v5-pi, Hopper-v5-scn" in message


def test_a_negative_stall_limit_exits_2_with_one_line(capsys):
    assert "--stall-min must be a number of minutes, 0 or more, got -1.0" in error_line(
        main, ["tiny", "--stall-min", "-1", "--dry-run"], capsys
    )


# ------------------------------------------------------------------ the watchdog, on a clock of its own


def test_until_the_first_chunk_the_watchdog_allows_the_compile_its_time():
    watchdog = Watchdog(floor=60.0, size=-1, last_change=0.0, compile_seconds=300.0)
    watchdog.observe(0.5, 100)  # the header
    watchdog.observe(299.5, 100)  # imports and compile: no rows yet, however short the floor
    assert not watchdog.stalled(299.5) and watchdog.stalled(301.0)
    watchdog.observe(300.5, 200)  # the first chunk's rows, just in time
    assert watchdog.limit() == 60.0  # the floor alone, until a gap between chunks is seen
    assert not watchdog.stalled(360.0) and watchdog.stalled(361.0)


def test_the_watchdog_allows_twenty_times_the_median_gap_between_chunks_when_that_is_longer():
    watchdog = Watchdog(floor=60.0, size=-1, last_change=0.0)
    # the header, the first chunk after a 99.5 s compile, then gaps of 10, 10 and 80 s
    for i, t in enumerate([0.5, 100.0, 110.0, 120.0, 200.0]):
        watchdog.observe(t, 100 * i)
    assert watchdog.gaps == [10.0, 10.0, 80.0]  # not the compile
    assert watchdog.limit() == 200.0  # 20 x the median (10 s), above the floor
    watchdog.observe(399.0, 400)  # no growth: the clock runs on from the last chunk
    assert not watchdog.stalled(399.0) and watchdog.stalled(400.5)
    assert watchdog.quiet_for(400.5) == 200.5


def test_the_compile_after_the_header_does_not_raise_the_limit():
    """A run frozen after its first chunk is a stall after `floor` seconds, however long it
    took to compile."""
    watchdog = Watchdog(floor=30.0, size=-1, last_change=0.0)
    watchdog.observe(1.0, 200)  # the header
    watchdog.observe(91.0, 600)  # the first chunk, after a 90 s compile
    assert watchdog.limit() == 30.0
    assert watchdog.stalled(121.5)


def test_a_growing_file_never_stalls():
    watchdog = Watchdog(floor=5.0, size=0, last_change=0.0)
    for t in range(1, 1000):
        watchdog.observe(float(t), t)
        assert not watchdog.stalled(t + 4.9)


def test_the_run_lock_names_its_holder_and_is_released(tmp_path):
    assert holder(tmp_path) is None
    with exclusive(tmp_path):
        assert holder(tmp_path) == os.getpid()
        with pytest.raises(ConfigError, match=f"being trained by another process \\(pid {os.getpid()}\\)"):
            with exclusive(tmp_path):
                pass
    assert holder(tmp_path) is None


# ------------------------------------------------------------------ real runs, local executor


@pytest.fixture(scope="module")
def tiny_grid(tmp_path_factory):
    """configs/sweeps/tiny.yaml (pi with checkpoint_every 1, mlp with 2) run to the end once."""
    out = tmp_path_factory.mktemp("sweep") / "tiny"
    result = sweep("tiny", "--out", out)
    return out, result


@pytest.mark.slow
def test_a_grid_runs_every_cell_to_a_complete_evaluated_run(tiny_grid):
    out, result = tiny_grid
    assert result.returncode == 0, result.stdout + result.stderr
    cells = load_sweep("tiny", out=str(out)).cells
    assert [cell.name for cell in cells] == [
        "brax-inverted_pendulum-pi-checkpoint_every=1",
        "brax-inverted_pendulum-mlp-checkpoint_every=2",
    ]
    for cell in cells:
        run = cell.run_dir
        assert {"config.yaml", "metrics.csv", "summary.json", "eval.json"} <= {p.name for p in run.iterdir()}
        assert config_lib.load(run / "config.yaml") == cell.config
        rows = read_metrics(run)
        assert len(rows) == cell.config.num_updates * cell.config.seeds
        assert saved_updates(run)[-1] == cell.config.num_updates
    assert result.stdout.count(": completed") == 2
    assert "2 completed" in result.stdout


@pytest.mark.slow
def test_the_same_command_again_runs_nothing_and_status_shows_each_cell(tiny_grid):
    out, _ = tiny_grid
    metrics = sorted(out.glob("*/metrics.csv"))
    before = [p.stat().st_mtime_ns for p in metrics]
    again = sweep("tiny", "--out", out)
    assert again.returncode == 0, again.stderr
    assert [p.stat().st_mtime_ns for p in metrics] == before
    dry = sweep("tiny", "--out", out, "--dry-run")
    assert "0 of 2 cells to run" in dry.stdout
    status = sweep("tiny", "--out", out, "--status")
    lines = status.stdout.splitlines()
    header = ["cell", "state", "env", "steps/seed", "final", "reward", "eval", "wall", "env", "steps/s"]
    assert lines[0].split() == header
    row = next(line for line in lines if line.startswith("brax-inverted_pendulum-mlp-checkpoint_every=2"))
    assert row.split()[1:3] == ["completed", "256/256"] and row.split()[4] == "yes"
    assert lines[-1].endswith("; every cell completed")


@pytest.mark.slow
def test_a_cell_that_holds_another_config_is_refused_before_anything_runs(tiny_grid, tmp_path):
    out, _ = tiny_grid
    changed = write_sweep(
        tmp_path / "changed.yaml",
        base="tiny",
        out=str(out),
        set={"learning_rate": 1e-3},
        grid={"policy": ["pi", "mlp"], "checkpoint_every": [1, 2]},
    )
    result = sweep(changed, "--dry-run")
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1
    assert (
        "cell brax-inverted_pendulum-pi-checkpoint_every=1: " in result.stderr
        and "holds a run with learning_rate=0.0003, but the sweep asks for learning_rate=0.001" in result.stderr
    )


@pytest.mark.slow
def test_a_locked_run_directory_is_refused_by_train(tiny_grid, capsys):
    out, _ = tiny_grid
    run = out / "brax-inverted_pendulum-pi-checkpoint_every=1"
    with exclusive(run):
        err = error_line(train_command.main, ["--resume", str(run), "--steps", "512", "--no-progress"], capsys)
    assert f"is being trained by another process (pid {os.getpid()})" in err
