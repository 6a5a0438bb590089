import pathlib

import pytest

from pi_jax import config as config_lib
from pi_jax.config import Config, ConfigError

CONFIG_FILES = sorted((pathlib.Path(__file__).parent.parent / "configs").glob("*.yaml"))


@pytest.mark.parametrize("path", CONFIG_FILES, ids=lambda p: p.name)
def test_every_config_file_loads(path):
    assert isinstance(config_lib.load(path), Config)


def test_paper_preset_has_the_paper_hyperparameters():
    c = config_lib.load("paper")
    assert (c.total_steps, c.steps_per_update, c.num_epochs, c.num_minibatches) == (2_000_000, 2048, 10, 32)
    assert (c.learning_rate, c.adam_eps, c.gamma, c.gae_lambda, c.clip_epsilon) == (3e-4, 1e-8, 0.99, 0.95, 0.2)
    assert (c.entropy_coef, c.value_coef, c.max_grad_norm) == (0.0, 0.5, 0.5)
    assert (c.seeds, c.lstm_hidden_size, c.lstm_layers) == (5, 64, 1)


def test_derived_sizes():
    c = Config(total_steps=5000, num_envs=32, rollout_length=64)
    assert c.steps_per_update == 2048
    assert c.num_updates == 3 and c.env_steps_per_seed == 6144
    assert c.envs_per_minibatch == 1
    part = Config(seeds=2, first_seed=3)
    assert part.seed_numbers == [3, 4] and part.seed_index(4) == 1 and Config(seeds=2).seed_numbers == [1, 2]
    with pytest.raises(ConfigError, match="seed 5 is not in this run; it has seeds 3 to 4"):
        part.seed_index(5)


@pytest.mark.parametrize(
    "values, message",
    [
        ({"env": "pong"}, "unknown env 'pong'; valid envs: Hopper-v5, Walker2d-v5"),
        ({"policy": "gru"}, "unknown policy 'gru'; valid policies: pi, mlp"),
        ({"seeds": 0}, "seeds must be at least 1"),
        ({"first_seed": 0}, "first_seed must be at least 1"),
        ({"total_steps": 0}, "total_steps must be at least 1"),
        ({"num_envs": 30}, "num_envs (30) must be divisible by num_minibatches (32)"),
        ({"learning_rate": "fast"}, "config key 'learning_rate' expects float"),
        ({"num_envs": 2.5}, "config key 'num_envs' expects int"),
        ({"lr": 1e-3}, "unknown config key 'lr'"),
    ],
)
def test_bad_values_are_one_line_errors(values, message):
    with pytest.raises(ConfigError) as info:
        config_lib.from_dict(values)
    assert message in str(info.value)
    assert "\n" not in str(info.value)


def test_overrides_are_parsed_as_yaml():
    key, value = config_lib.parse_override("learning_rate=1e-3")
    assert config_lib.from_dict({key: value}).learning_rate == 1e-3
    assert config_lib.from_dict({"total_steps": "2e6"}).total_steps == 2_000_000
    assert config_lib.parse_override("mlp_hidden_sizes=[32, 32]") == ("mlp_hidden_sizes", [32, 32])
    c = config_lib.from_dict(dict([config_lib.parse_override("mlp_hidden_sizes=[32, 32]")]))
    assert c.mlp_hidden_sizes == (32, 32)
    with pytest.raises(ConfigError, match="expects key=value"):
        config_lib.parse_override("learning_rate")


def test_unreadable_config_file(tmp_path):
    with pytest.raises(ConfigError, match="cannot read config file"):
        config_lib.load(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("num_envs: [unclosed\n")
    with pytest.raises(ConfigError, match="cannot read config file"):
        config_lib.load(bad)


def test_the_papers_names_mean_gymnasiums_tasks_and_brax_keeps_its_own_names():
    assert [config_lib.canonical_task(n) for n in ("hopper", "Hopper-v5", "hopper-v5", "HOPPER")] == ["Hopper-v5"] * 4
    assert config_lib.canonical_task("brax-hopper") == "brax-hopper"
    assert config_lib.load("paper").env == "Hopper-v5"
    assert {config_lib.paper_task(t) for t in ("Hopper-v5", "brax-hopper", "hopper")} == {"hopper"}


def test_a_saved_run_from_before_gymnasiums_tasks_reads_as_brax(tmp_path):
    (tmp_path / "config.yaml").write_text("env: walker2d\npolicy: mlp\n")
    assert config_lib.load_saved(tmp_path / "config.yaml").env == "brax-walker2d"
    assert config_lib.load(tmp_path / "config.yaml").env == "Walker2d-v5"  # a preset: today's meaning


def test_the_balanced_preset_is_the_papers_but_for_the_pi_policys_lstm_step():
    paper, balanced = config_lib.load("paper"), config_lib.load("balanced")
    assert balanced.lstm_learning_rate_scale == 0.3
    assert balanced.replace(lstm_learning_rate_scale=1.0) == paper
