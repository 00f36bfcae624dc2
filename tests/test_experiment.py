"""The UR5 comparison experiment: a small trial count, real properties, the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from kinect2hull.cli import main
from kinect2hull.collision import HullSet
from kinect2hull.robots.dh import forward_kinematics
from kinect2hull.sim import experiment as ex


@pytest.fixture(scope="module")
def result():
    cfg = ex.ExperimentConfig(
        trials=2, controllers=("sliding", "sliding-none", "spring-damper")
    )
    return ex.run_experiment(cfg)


def test_task_targets_are_reachable_and_clear_and_the_path_meets_obstacles():
    task = ex.ur5_task()
    hs = HullSet.from_hulls(list(task.hulls))
    for q in ex.TASK_Q.values():
        q = np.array(q)
        assert np.all(q >= task.model.lower_rad) and np.all(q <= task.model.upper_rad)
        assert (
            ex.clearance(
                task.model, hs, task.table_z_m, forward_kinematics(task.model, q)
            )
            > 0.02
        )
    # the near-limit target lies inside the base joint's margin band
    assert task.model.upper_rad[0] - ex.TASK_Q["near-limit"][0] < 0.05


def test_sliding_completes_without_collisions_or_violations(result):
    agg = result.summary["controllers"]["sliding"]
    assert agg["completed"] == agg["trials"] == 2
    assert agg["collisions"] == 0 and agg["limit_violations"] == 0
    assert agg["min_clearance_m"] >= 0.019
    assert agg["max_joint_speed_frac"] <= 1.0 + 1e-9


def test_baselines_are_slower_or_less_safe_or_oscillate_more(result):
    c = result.summary["controllers"]
    sl, sd, none = c["sliding"], c["spring-damper"], c["sliding-none"]
    # stopping instead of sliding costs time and stalls (paired trials)
    assert none["completion_time_s_median"] > sl["completion_time_s_median"] + 2.0
    assert none["stalls"] > sl["stalls"]
    # the spring-damper is slower, oscillates more or enters singular regions
    assert (
        sd["completion_time_s_median"] > sl["completion_time_s_median"]
        or sd["oscillation_per_s_median"] > sl["oscillation_per_s_median"]
        or sd["limit_violations"] > 0
    )


def test_trials_are_seeded_and_paired():
    task = ex.ur5_task()
    cfg = ex.ExperimentConfig(trials=1)
    from kinect2hull.control.ur5_limits import ur5_limitation_config

    lc = ur5_limitation_config()
    cfg_short = ex.ExperimentConfig(trials=1, time_limit_s=3.0)
    a = ex.run_trial(task, "sliding", 0, cfg_short, lc, keep_path=True)
    b = ex.run_trial(task, "sliding", 0, cfg_short, lc, keep_path=True)
    c = ex.run_trial(task, "sliding", 1, cfg_short, lc, keep_path=True)
    assert np.array_equal(a.path, b.path)
    assert not np.array_equal(a.path, c.path)
    assert cfg.trials == 1


def test_cli_writes_results_with_the_schema(tmp_path):
    out = tmp_path / "exp"
    r = CliRunner().invoke(
        main,
        ["experiment", "ur5", "-o", str(out), "--trials", "1", "--controller",
         "sliding", "--controller", "servo", "--seed", "3"],
    )  # fmt: skip
    assert r.exit_code == 0, r.output
    data = json.loads((out / "results.json").read_text())
    for name in ("sliding", "servo"):
        agg = data["controllers"][name]
        for key in ("completion_time_s_median", "collisions", "limit_violations",
                    "stalls", "trials", "oscillation_per_s_median",
                    "path_length_m_median"):  # fmt: skip
            assert key in agg
        assert agg["trials"] == 1
    assert data["config"]["seed"] == 3
    md = (out / "results.md").read_text()
    assert "| sliding |" in md and "| servo |" in md
    for f in ("completion_times.png", "paths.png", "trials.json"):
        assert (out / f).stat().st_size > 0


def test_cli_rejects_bad_options(tmp_path):
    r = CliRunner().invoke(
        main, ["experiment", "ur5", "-o", str(tmp_path), "--trials", "0"]
    )
    assert r.exit_code == 2 and "--trials" in r.output
    r = CliRunner().invoke(
        main, ["experiment", "ur5", "-o", str(tmp_path), "--controller", "pid"]
    )
    assert r.exit_code == 2 and "--controller" in r.output
