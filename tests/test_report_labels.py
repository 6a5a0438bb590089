"""How the report names runs: an ablation's variants of one policy get their own labels,
columns and colours; runs that differ only in how they were run do not."""

import pathlib

import numpy as np

from pi_jax import config as config_lib
from pi_jax.analysis.curves import POLICY_COLOURS, colours
from pi_jax.analysis.runs import RunCurves, label_parts, policy_label, with_variant_labels
from pi_jax.analysis.tables import table_rows
from pi_jax.config import Config


def run(policy="pi", algorithm="ppo", final=100.0, preset=None, **config):
    base = config_lib.load(preset) if preset else Config()
    cfg = base.replace(policy=policy, algorithm=algorithm, **config)
    rewards = {1: final, 2: final}
    return RunCurves(
        pathlib.Path(f"{cfg.env}-{policy}"),
        cfg.env,
        policy_label(policy, algorithm),
        [1, 2],
        np.zeros(0),
        np.zeros((2, 0)),
        rewards,
        rewards,
        None,
        [],
        cfg,
    )


def test_variants_of_one_policy_are_labelled_by_the_keys_they_change():
    runs = [run(), run(lstm_layers=2), run(lstm_hidden_size=128, learning_rate=1e-3), run("mlp")]
    labels = [r.policy for r in with_variant_labels(runs)]
    assert labels == ["pi", "pi[lstm_layers=2]", "pi[learning_rate=0.001,lstm_hidden_size=128]", "mlp"]
    assert label_parts("pi/acktr[lstm_layers=2]") == ("pi", "acktr", "lstm_layers=2")
    assert label_parts("mlp") == ("mlp", "", "")


def test_runs_that_differ_in_length_or_saving_alone_are_not_variants():
    runs = [run(), run(total_steps=1_000_000, checkpoint_every=5, keep_checkpoints=1, seeds=3)]
    assert [r.policy for r in with_variant_labels(runs)] == ["pi", "pi"]


def test_a_tasks_own_default_is_not_a_variant():
    """brax's swimmer runs on `generalized` only (config.as_run); every other task on mjx."""
    swimmer = run(env="brax-swimmer", backend="generalized")
    runs = [run(), swimmer, run(env="brax-swimmer", backend="generalized", lstm_layers=2)]
    assert [r.policy for r in with_variant_labels(runs)] == ["pi", "pi", "pi[lstm_layers=2]"]
    assert [r.policy for r in with_variant_labels([run(), run(backend="positional")])] == [
        "pi",
        "pi[backend=positional]",
    ]


def test_a_key_every_run_of_a_label_shares_is_not_a_variant():
    runs = [run(algorithm="acktr", learning_rate=0.25), run(algorithm="acktr", learning_rate=0.25, lstm_layers=2)]
    assert [r.policy for r in with_variant_labels(runs)] == ["pi/acktr", "pi/acktr[lstm_layers=2]"]


def test_a_run_of_a_named_preset_is_labelled_by_its_name():
    """Each learner's own preset (paper, acktr) keeps the plain label; another preset's runs are
    named by it, not by the many keys it changes (acktr_cont changes eleven of acktr's), wherever
    a run of the same learner leaves it, of this policy or another."""
    runs = [
        run(preset="paper"),
        run(preset="balanced"),
        run(preset="balanced", lstm_layers=2),
        run(algorithm="acktr", preset="acktr"),
        run(algorithm="acktr", preset="acktr_cont"),
        run("mlp", algorithm="acktr", preset="acktr_cont"),
    ]
    assert [r.policy for r in with_variant_labels(runs)] == [
        "pi",
        "pi[balanced]",
        "pi[lstm_learning_rate_scale=0.3,lstm_layers=2]",
        "pi/acktr",
        "pi/acktr[acktr_cont]",
        "mlp/acktr[acktr_cont]",  # the only mlp/acktr, but pi/acktr is at another preset
    ]
    assert [r.policy for r in with_variant_labels(runs[1:3])] == ["pi", "pi[lstm_layers=2]"]
    assert [r.policy for r in with_variant_labels(runs[4:])] == ["pi/acktr", "mlp/acktr"]


def test_a_key_of_a_branch_a_policy_lacks_tells_nothing_apart():
    """`balanced` changes PI's recurrent branch only: its PI beside the paper's MLP and SCN (which
    train the same under both) reads "pi", and an MLP with lstm_layers=2 is the MLP."""
    runs = [run(preset="balanced"), run("mlp", preset="paper"), run("scn", preset="paper"), run("mlp", lstm_layers=2)]
    assert [r.policy for r in with_variant_labels(runs)] == ["pi", "mlp", "scn", "mlp"]
    assert [r.policy for r in with_variant_labels([*runs, run("lstm")])][0] == "pi[balanced]"


def test_a_lone_run_keeps_its_label_whatever_its_config():
    runs = [run(algorithm="acktr", learning_rate=0.25), run(nonlinear_hidden_sizes=(32, 32))]
    assert [r.policy for r in with_variant_labels(runs)] == ["pi/acktr", "pi"]
    tuples = [run(), run(nonlinear_hidden_sizes=(32, 32))]
    assert [r.policy for r in with_variant_labels(tuples)][1] == "pi[nonlinear_hidden_sizes=32x32]"


def test_variants_get_columns_after_their_policy_and_colours_of_their_own():
    runs = with_variant_labels([run("mlp", final=50.0), run(lstm_layers=2, final=300.0), run(final=200.0)])
    table = table_rows(runs)
    assert table.header == [
        "task", "average: pi", "average: pi[lstm_layers=2]", "average: mlp",
        "final: pi", "final: pi[lstm_layers=2]", "final: mlp",
    ]  # fmt: skip
    assert table.rows[0][4:] == ["200.0 ± 0.0", "300.0 ± 0.0", "50.0 ± 0.0"]
    assert table.bold == set()  # the variant beats the plain PI, which is then not bold
    colour = colours(["pi", "pi[lstm_layers=2]", "pi/acktr", "mlp"])
    assert colour["pi"] == colour["pi/acktr"] == POLICY_COLOURS["pi"] and colour["mlp"] == POLICY_COLOURS["mlp"]
    assert colour["pi[lstm_layers=2]"] not in POLICY_COLOURS.values()
