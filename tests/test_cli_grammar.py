"""One CLI grammar: global options before or after every command (enumerated from
`main.commands`, so commands added later are covered), one usage-error format, no
internal option names, typed choices/counts, metavars, explicit 0 honoured, -v/-q,
progress bars on stderr only, exit 130 on Ctrl-C."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from click.testing import CliRunner

from kinect2hull.cli import _LAZY_COMMANDS, main
from kinect2hull.exchange.hulls_json import write_hulls
from kinect2hull.hulls import hull_from_points

CUBE = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float) * 0.2
GLOBAL = ["--json", "--seed", "7", "-v", "-q", "--debug"]


def run(*args, env=None):
    return CliRunner().invoke(
        main, [str(a) for a in args], catch_exceptions=False, env=env
    )


@pytest.fixture()
def hulls_file(tmp_path):
    path = tmp_path / "hulls.json"
    write_hulls(path, [hull_from_points(CUBE + [0.5, 0.0, 0.0], "boxA", 0)])
    return path


def _usage_line(res) -> str:
    """The single 'error: ... (see ... --help)' line of a usage error."""
    assert res.exit_code == 2, (res.output, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith("error: ") and lines[0].endswith("--help')"), lines[0]
    assert "Usage:" not in res.stderr and "Traceback" not in res.stderr
    return lines[0]


def test_every_command_is_in_the_lazy_table_and_accepts_the_global_options():
    names = sorted(main.commands)  # imports every command module
    assert set(_LAZY_COMMANDS) <= set(names)
    assert len(names) >= 13
    for name in names:
        for args in (GLOBAL + [name, "--help"], [name, *GLOBAL, "--help"]):
            res = run(*args)
            assert res.exit_code == 0, (args, res.stderr)
            assert "Usage:" in res.output


def test_global_options_after_the_command_take_effect(hulls_file):
    before = run("--json", "--seed", "3", "check", hulls_file, "--sphere", "0,0,0,0.1")
    after = run("check", hulls_file, "--sphere", "0,0,0,0.1", "--json", "--seed", "3")
    assert before.exit_code == after.exit_code == 0, after.stderr
    assert json.loads(after.stdout) == json.loads(before.stdout)
    out = hulls_file.with_suffix(".obj")
    res = run("export", hulls_file, "--format", "obj", "-o", out, "--json", "--seed", "1")
    assert res.exit_code == 0, res.stderr
    assert isinstance(json.loads(res.stdout), dict) and out.exists()


def test_command_seed_wins_over_the_global_one(tmp_path):
    a = run("--seed", "1", "synth", "-o", tmp_path / "a", "--seed", "5")
    b = run("synth", "-o", tmp_path / "b", "--seed", "5")
    c = run("synth", "-o", tmp_path / "c", "--seed", "1")
    assert a.exit_code == b.exit_code == c.exit_code == 0, a.stderr
    depth = [(tmp_path / n / "depth.png").read_bytes() for n in "abc"]
    assert depth[0] == depth[1] != depth[2]


@pytest.mark.parametrize(
    "args, match",
    [
        (["nonexist"], "no such command 'nonexist'"),
        (["chek"], "did you mean check?"),
        (["check"], "Missing argument 'HULLS'"),
        (["--seed", "x", "check"], "'x' is not a valid integer"),
        (["check", "h.json", "--bogus"], "No such option '--bogus'"),
        (["check", "h.json", "--backend", "nope"], "'nope' is not one of"),
        (["scan-to-hulls", "f", "-o", "o", "--method", "foo"], "'foo' is not one of"),
        (["scan-to-hulls", "f", "-o", "o", "--cluster-min-points", "10.5"], "integer"),
        (["scan-to-hulls", "f", "-o", "o", "--support-up", "1"], "expected 3"),
        (["batch", "in", "-o", "o", "--workers", "0"], "0 is not in the range"),
    ],
)
def test_usage_errors_are_one_line_in_one_format(args, match):
    line = _usage_line(run(*args))
    assert match in line, line
    assert "Config__" not in line and "Config--" not in line  # no internal names


def test_config_errors_name_the_option(tmp_path):
    from kinect2hull.cli.options import _as_option_names

    msg = _as_option_names("filter grid_stride: must be >= 1, got 0", {"grid_stride": 0})
    assert msg == "--grid-stride: must be >= 1, got 0"


def test_metavars_say_what_values_are():
    text = run("scan-to-hulls", "--help").output
    assert re.search(r"--intrinsics FX,FY,CX,CY", text)
    assert re.search(r"--workspace-min-m X,Y,Z", text)
    assert re.search(r"--voxel-size-m M\b", text)
    assert re.search(r"--grid-stride N\b", text)
    assert re.search(r"--method \[wcseg\|coacd\]", text)


def _poses(folder):
    return [
        np.array(json.loads((f / "camera.json").read_text())["camera_to_world"])
        for f in sorted(folder.glob("frame_*"))
    ]


def test_explicit_zero_jitter_is_honoured(tmp_path):
    still = tmp_path / "still"
    res = run(
        "synth",
        "-o",
        still,
        "--frames",
        "2",
        "--jitter-pos-m",
        "0",
        "--jitter-rot-deg",
        "0",
    )
    assert res.exit_code == 0, res.stderr
    p = _poses(still)
    assert len(p) == 2 and np.array_equal(p[0], p[1])
    moved = tmp_path / "moved"
    assert run("synth", "-o", moved, "--frames", "2").exit_code == 0
    q = _poses(moved)
    assert not np.array_equal(q[0], q[1])  # the sequence default still jitters


def test_progress_bar_on_stderr_and_silenced_by_q_and_json(tmp_path):
    env = {"KINECT2HULL_PROGRESS": "always"}
    res = run("synth", "-o", tmp_path / "a", "--frames", "2", env=env)
    assert res.exit_code == 0
    assert "synth" in res.stderr and "2/2" in res.stderr and "frame" in res.stderr
    assert "2/2" not in res.stdout
    for extra in (["-q"], ["--json"]):
        res = run("synth", "-o", tmp_path / "b", "--frames", "2", *extra, env=env)
        assert res.exit_code == 0 and "2/2" not in res.stderr, (extra, res.stderr)
    res = run("synth", "-o", tmp_path / "c", "--frames", "2", "-q")  # CliRunner: no tty
    assert res.stderr == ""


def test_verbose_shows_stage_timings_and_quiet_hides_them(tmp_path):
    frame = tmp_path / "f"
    assert run("synth", "-o", frame).exit_code == 0
    res = run("scan-to-hulls", frame, "-o", tmp_path / "o", "--no-preview", "-v")
    assert res.exit_code == 0, res.stderr
    assert re.search(r"ingest: \d+ points \(\d+\.\d+ s\)", res.stderr), res.stderr
    assert re.search(r"filter: \d+ object\(s\).*removed .*\(\d+\.\d+ s\)", res.stderr)
    assert re.search(r"segment: \d+ hull\(s\) \(\d+\.\d+ s\)", res.stderr)
    res = run("scan-to-hulls", frame, "-o", tmp_path / "o", "--no-preview", "-q")
    assert res.exit_code == 0 and "ingest:" not in res.stderr


def test_ctrl_c_exits_130_with_one_line(tmp_path, monkeypatch):
    from kinect2hull import pipeline

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(pipeline, "run_synth", interrupted)
    res = run("synth", "-o", tmp_path / "x")
    assert res.exit_code == 130
    assert res.stderr.strip() == "error: interrupted"


class _Recorder:
    def __init__(self):
        self.bars = []

    def __call__(self, desc, total, unit):
        rec = {"desc": desc, "total": total, "unit": unit, "n": 0, "closed": False}
        self.bars.append(rec)

        class Bar:
            def update(self, n=1):
                rec["n"] += n

            def set_postfix_str(self, s="", refresh=True):
                rec["postfix"] = s

            def close(self):
                rec["closed"] = True

        return Bar()


def test_only_the_outermost_task_shows_a_bar():
    from kinect2hull import progress

    rec = _Recorder()
    old = progress.set_sink(rec)
    try:
        with progress.task("batch", total=2, unit="frame") as outer:
            with progress.task("coacd", total=5) as inner:
                inner.update(5)
            outer.update(2)
    finally:
        progress.set_sink(old)
    assert [(b["desc"], b["total"], b["n"], b["closed"]) for b in rec.bars] == [
        ("batch", 2, 2, True)
    ]


def test_coacd_reports_progress_per_object():
    from kinect2hull import progress
    from kinect2hull.decompose import run_coacd_guarded

    v = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    f = np.array(
        [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
         [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]]
    )  # fmt: skip
    rec = _Recorder()
    old = progress.set_sink(rec)
    try:
        parts = run_coacd_guarded([(v, f), (v * 0.5, f)], {"threshold": 0.5}, 60.0)
    finally:
        progress.set_sink(old)
    assert len(parts) == 2 and all(parts)
    assert [(b["desc"], b["total"], b["n"]) for b in rec.bars] == [("coacd", 2, 2)]


def test_experiment_shows_a_trial_bar(tmp_path):
    env = {"KINECT2HULL_PROGRESS": "always"}
    args = ["experiment", "ur5", "--trials", "1", "--controller", "sliding"]
    res = run(*args, "-o", tmp_path / "e", "--no-plots", env=env)
    assert res.exit_code == 0, res.stderr
    assert "experiment" in res.stderr and "1/1" in res.stderr and "trial" in res.stderr
