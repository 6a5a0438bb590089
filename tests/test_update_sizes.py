"""How large each run's updates were (pi_jax/analysis/update_sizes.py): window means by hand, and
the committed Table-1 campaign's KL table as issue 28 quotes it."""

import math

import pytest
from conftest import ROOT

from pi_jax.analysis.runs import load_run
from pi_jax.analysis.update_sizes import kl_table, parse_window, run_window_means, updates_table, window_means
from pi_jax.config import ConfigError


def test_window_means_average_every_seed_inside_the_window_and_skip_empty_cells():
    rows = [
        {"update": u, "approx_kl": float(u), "final_kl": math.nan if u < 300 else 1.0}
        for u in (199, 200, 300, 600, 601)
        for _seed in (1, 2)
    ]
    means = window_means(rows, (200, 600))
    assert means["approx_kl"] == pytest.approx((200 + 300 + 600) / 3)
    assert means["final_kl"] == 1.0
    assert math.isnan(means["clip_fraction"]) and math.isnan(means["update_norm_lstm"])


def test_the_committed_campaign_shows_pis_updates_several_times_larger_in_kl():
    cells = [load_run(ROOT / "results" / "table1" / f"brax-walker2d-{p}") for p in ("pi", "scn", "mlp")]
    lines = updates_table(cells, run_window_means(cells)).splitlines()
    assert lines[0] == "| task | policy | approx_kl | clip_fraction | final reward |"  # logged before the diagnostics
    assert lines[2:5] == [  # the final rewards are Table 1's
        "| brax-walker2d | pi | 0.182 | 0.643 | 2050.3 ± 685.0 |",
        "| brax-walker2d | scn | 0.0273 | 0.333 | 3392.9 ± 898.3 |",
        "| brax-walker2d | mlp | 0.0261 | 0.323 | 2679.1 ± 717.5 |",
    ]


def test_the_kl_table_is_issue_28s_table_of_the_committed_campaign():
    tasks = ("hopper", "walker2d", "halfcheetah", "ant", "humanoid")
    cells = [load_run(ROOT / "results" / "table1" / f"brax-{t}-{p}") for t in tasks for p in ("pi", "scn", "mlp")]
    assert kl_table(run_window_means(cells)).splitlines()[:7] == [
        "| task | pi | scn | mlp |",
        "| --- | --- | --- | --- |",
        "| brax-hopper | 0.070 / 0.42 | 0.019 / 0.24 | 0.019 / 0.24 |",
        "| brax-walker2d | 0.182 / 0.64 | 0.027 / 0.33 | 0.026 / 0.32 |",
        "| brax-halfcheetah | 0.189 / 0.66 | 0.035 / 0.38 | 0.032 / 0.37 |",
        "| brax-ant | 0.346 / 0.69 | 0.064 / 0.50 | 0.048 / 0.47 |",
        "| brax-humanoid | 0.932 / 0.82 | 0.325 / 0.75 | 0.206 / 0.71 |",
    ]
    assert kl_table(run_window_means(cells[:1] + cells[4:5])).splitlines()[2:4] == [  # hopper's pi, walker2d's scn
        "| brax-hopper | 0.070 / 0.42 | – |",
        "| brax-walker2d | – | 0.027 / 0.33 |",
    ]
    # the columns follow the policy order, whatever the order of the runs
    header = kl_table(run_window_means([cells[4], cells[5], cells[3]])).splitlines()[0]  # walker2d scn, mlp; pi
    assert header == "| task | pi | scn | mlp |"


def test_the_window_is_the_users_and_a_bad_one_is_a_one_line_error():
    assert parse_window("75-100") == (75, 100)
    for text in ("100-75", "0-10", "75", "a-b", "-5-10"):
        with pytest.raises(ConfigError, match="--updates expects FIRST-LAST"):
            parse_window(text)
    cell = load_run(ROOT / "results" / "table1" / "brax-walker2d-pi")
    assert "Means over updates 1-20 " in updates_table([cell], run_window_means([cell], (1, 20)), (1, 20))
    never = run_window_means([cell], (2000, 3000))  # the run never got there
    assert updates_table([cell], never, (2000, 3000)) is None and kl_table(never, (2000, 3000)) is None


def test_exact_kl_shows_where_the_in_sample_kl_misleads():
    """Humanoid-v5's committed PI cell: approx_kl's mean is carried by rare in-sample spikes, 20 x
    MLP's; the closed-form exact_kl, which reads no sampled action, is 2.9 x MLP's."""
    cells = [load_run(ROOT / "results" / "gym" / f"Humanoid-v5-{p}") for p in ("pi", "mlp")]
    lines = updates_table(cells, run_window_means(cells)).splitlines()
    header = lines[0].strip("| ").split(" | ")
    assert header[2:5] == ["approx_kl", "final_kl", "exact_kl"]
    pi, mlp = ([float(x) for x in line.strip("| ").split(" | ")[2:5]] for line in lines[2:4])
    assert pi[0] / mlp[0] > 15 and 2.5 < pi[2] / mlp[2] < 3.5
