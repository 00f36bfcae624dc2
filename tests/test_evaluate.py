"""Evaluation metrics on hull sets with known answers; the evaluate command."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from click.testing import CliRunner

from kinect2hull.cli import main
from kinect2hull.errors import DataError
from kinect2hull.evaluate import (
    EvalConfig,
    TrueObject,
    evaluate_hulls,
    evaluate_points,
    mesh_volume,
)
from kinect2hull.exchange.hulls_json import write_hulls
from kinect2hull.hullops import bounded_hull

CFG = EvalConfig(n_surface_samples=5000, n_volume_samples=100000, n_hull_samples=2000)


def _box(lo, hi):
    m = trimesh.creation.box(bounds=[lo, hi])
    return TrueObject("box", np.asarray(m.vertices), np.asarray(m.faces)), m


def test_exact_hull_scores_perfectly():
    obj, m = _box([0, 0, 0], [0.1, 0.2, 0.1])
    h = bounded_hull(m.vertices, "obj0-p0", 0)
    r = evaluate_hulls([h], [obj], np.random.default_rng(0), CFG)
    row = r["objects"][0]
    assert row["coverage"] == 1.0 and row["parts"] == 1 and r["phantom_hulls"] == 0
    assert abs(row["excess_volume"] - 1.0) <= 4 * row["excess_volume_se"] + 1e-4
    assert mesh_volume(obj.vertices, obj.faces) == pytest.approx(0.002)


def test_phantom_small_and_split_hulls():
    obj, m = _box([0, 0, 0], [0.1, 0.1, 0.1])
    half = bounded_hull(np.asarray(m.vertices) * [0.5, 1, 1], "obj0-p0", 0)
    other = bounded_hull(
        np.asarray(m.vertices) * [0.5, 1, 1] + [0.05, 0, 0], "obj0-p1", 0
    )
    far = bounded_hull(np.asarray(m.vertices) + [1.0, 0, 0], "obj1-p0", 1)
    r = evaluate_hulls([half, far], [obj], np.random.default_rng(0), CFG)
    assert r["phantom_hulls"] == 1 and r["phantom_ids"] == ["obj1-p0"]
    assert 0.5 < r["objects"][0]["coverage"] < 0.9  # half the box is bare
    r2 = evaluate_hulls([half, other], [obj], np.random.default_rng(0), CFG)
    assert r2["objects"][0]["parts"] == 2 and r2["objects"][0]["coverage"] == 1.0
    assert r2["objects"][0]["excess_volume"] == pytest.approx(1.0, abs=0.02)
    shrunk = bounded_hull(np.asarray(m.vertices) * 0.98 + 0.001, "obj0-p0", 0)
    r3 = evaluate_hulls([shrunk], [obj], np.random.default_rng(0), CFG)
    assert (
        r3["objects"][0]["coverage"] < 0.5 and r3["objects"][0]["coverage_margin"] == 1.0
    )


def test_points_inside_and_errors():
    obj, m = _box([0, 0, 0], [0.1, 0.1, 0.1])
    h = bounded_hull(m.vertices, "obj0-p0", 0)
    pts = np.array([[0.05, 0.05, 0.05], [0.105, 0.05, 0.05], [0.5, 0.5, 0.5]])
    r = evaluate_points([h], pts, margin_m=0.01)
    assert r["points_inside"] == pytest.approx(1 / 3) and r[
        "points_inside_margin"
    ] == pytest.approx(2 / 3)
    with pytest.raises(DataError, match="no points"):
        evaluate_points([h], np.zeros((0, 3)))
    with pytest.raises(DataError, match="no objects"):
        evaluate_hulls([h], [], np.random.default_rng(0))


def test_cli_evaluate_json(tmp_path):
    obj, m = _box([0, 0, 0], [0.1, 0.1, 0.1])
    write_hulls(
        tmp_path / "hulls.json", [bounded_hull(m.vertices, "obj0-p0", 0)], method="wcseg"
    )
    scene = {
        "schema": "kinect2hull.scene/1",
        "frame": "world",
        "units": "m",
        "support_plane": [0, 0, 1, 0],
        "camera_to_world": np.eye(4).tolist(),
        "objects": [
            {
                "name": "box",
                "kind": "box",
                "pose": np.eye(4).tolist(),
                "mesh": {"vertices": m.vertices.tolist(), "faces": m.faces.tolist()},
            }
        ],
    }
    (tmp_path / "scene.json").write_text(json.dumps(scene))
    args = [
        "--json",
        "evaluate",
        str(tmp_path / "hulls.json"),
        "--scene",
        str(tmp_path / "scene.json"),
        "--surface-samples",
        "2000",
        "--volume-samples",
        "20000",
    ]
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 0, r.output
    doc = json.loads(r.output)
    assert doc["phantom_hulls"] == 0 and doc["objects"][0]["coverage"] == 1.0
    assert doc["objects"][0]["parts"] == 1 and doc["method"] == "wcseg"
    r = CliRunner().invoke(main, ["evaluate", str(tmp_path / "hulls.json")])
    assert r.exit_code == 2 and "--scene" in r.output
    r = CliRunner().invoke(
        main,
        [
            "evaluate",
            str(tmp_path / "hulls.json"),
            "--scene",
            str(tmp_path / "scene.json"),
        ],
    )
    assert r.exit_code == 0 and "phantom hulls: 0" in r.output
