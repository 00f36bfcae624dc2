"""Mutation generators of bench/fuzz.py: valid seeds and, per input kind, mutated
copies that declare whether they are valid by the documented rules (README
"Validation rules") and which exit codes are right for them."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from kinect2hull.config import FilterConfig
from kinect2hull.exchange.hulls_json import write_hulls
from kinect2hull.hulls import hull_from_points
from kinect2hull.segment import SegmentConfig

try:  # the range table of FilterConfig (absent before issue 16: baseline runs)
    from kinect2hull.config import _FILTER_RANGES
except ImportError:  # pragma: no cover
    from types import SimpleNamespace as _R

    _FILTER_RANGES = {
        "voxel_size_m": _R(lo=0.0),
        "grid_stride": _R(lo=1.0),
        "statistical_k": _R(lo=0.0),
        "cluster_min_points": _R(lo=1.0),
    }

OK, CHECK_OK = (0,), (0, 4)
CONFIG, DATA = (2,), (1,)


@dataclasses.dataclass
class Case:
    kind: str
    what: str
    args: list[str]
    expect: tuple[int, ...]
    valid: bool
    out: Path | None = None  # folder or file whose content must survive a failure


# ---------------------------------------------------------------- seeds


def make_seeds(d: Path) -> dict:
    import cv2

    d.mkdir(parents=True, exist_ok=True)
    w, h = 64, 48
    frame = d / "frame"
    frame.mkdir()
    z = np.full((h, w), 1500, np.uint16)
    z[15:35, 20:40] = 1200  # a box in front of a wall
    cv2.imwrite(str(frame / "depth.png"), z)
    cam = {"width": w, "height": h, "fx": 52.5, "fy": 52.5, "cx": 31.5, "cy": 23.5,
           "depth_scale": 1000.0, "depth_trunc_m": 4.0,
           "camera_to_world": np.eye(4).tolist()}  # fmt: skip
    (frame / "camera.json").write_text(json.dumps(cam))
    rng = np.random.default_rng(0)
    pts = rng.normal([0, 0, 1.5], 0.1, (60, 3))
    box = np.array([[x, y, z] for x in (0, 0.1) for y in (0, 0.2) for z in (0, 0.05)])
    hulls = [
        hull_from_points(box, "obj0-p0", 0),
        hull_from_points(box + 0.4, "obj1-p0", 1),
    ]
    hpath = write_hulls(d / "hulls.json", hulls)
    import open3d as o3d

    pc = o3d.geometry.PointCloud()
    pc.points = o3d.utility.Vector3dVector(pts)
    o3d.io.write_point_cloud(str(d / "c.pcd"), pc, write_ascii=False, compressed=True)
    return {"frame": frame, "camera": cam, "points": pts, "hulls": json.loads(
        hpath.read_text()), "hulls_path": hpath,
        "compressed_pcd": (d / "c.pcd").read_bytes()}  # fmt: skip


def ascii_ply(pts: np.ndarray) -> str:
    head = ["ply", "format ascii 1.0", f"element vertex {len(pts)}", "property float x",
            "property float y", "property float z", "end_header"]  # fmt: skip
    return "\n".join(head + [" ".join(f"{v:.6f}" for v in p) for p in pts]) + "\n"


def binary_ply(pts: np.ndarray, n: int | None = None) -> bytes:
    head = (f"ply\nformat binary_little_endian 1.0\nelement vertex "
            f"{len(pts) if n is None else n}\nproperty float x\nproperty float y\n"
            "property float z\nend_header\n")  # fmt: skip
    return head.encode() + pts.astype("<f4").tobytes()


def pcd(pts: np.ndarray, data: str, n: int | None = None, h: int = 1) -> bytes:
    n = len(pts) if n is None else n
    head = ("VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
            f"WIDTH {n // h}\nHEIGHT {h}\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\n"
            f"DATA {data}\n").encode()  # fmt: skip
    if data == "ascii":
        body = "".join(" ".join(f"{v:.6f}" for v in p) + "\n" for p in pts).encode()
    else:
        body = pts.astype("<f4").tobytes()
    return head + body


BAD_TOKENS = ["inf", "-inf", "nan", "abc", "1e400", "0x1G", "--1", "1.2.3", ","]


# ---------------------------------------------------------------- generators


def camera_cases(rng, seeds, d: Path, n: int) -> list[Case]:
    base = seeds["camera"]
    out = d / "out_cam"
    cases = []
    nums = ["fx", "fy", "cx", "cy", "depth_scale", "depth_trunc_m", "width", "height"]
    for i in range(n):
        doc = json.loads(json.dumps(base))
        r = rng.integers(12)
        text = None
        expect, valid = CONFIG, False
        if r == 0:
            k = str(rng.choice(list(doc)))
            j = int(rng.integers(len(k)))
            doc[k[:j] + k[j + 1 :] or "x"] = doc.pop(k)
            what = f"key {k} misspelt"
        elif r == 1:
            doc[str(rng.choice(["note", "pose", "K", "camera_to_wrld"]))] = 1
            what = "unknown key"
        elif r == 2:
            k = str(rng.choice(["width", "height", "fx", "fy", "cx", "cy"]))
            del doc[k]
            what = f"required {k} removed"
        elif r == 3:
            k = str(rng.choice(nums))
            v = [None, "525", True, [1.0], {}, -1.0, 0.0][int(rng.integers(7))]
            doc[k] = v
            what = f"{k} = {v!r}"
            if k in ("cx", "cy") and v == 0.0:  # on the image border: valid
                expect, valid = OK, True
        elif r == 4:
            k = str(rng.choice(nums))
            text = json.dumps({**doc, k: float(rng.choice([np.nan, np.inf]))})
            what = f"{k} non-finite"
        elif r == 5:
            m = np.array(doc["camera_to_world"])
            m[:3, :3] *= rng.uniform(1.1, 3.0)
            doc["camera_to_world"] = m.tolist()
            what = "camera_to_world scaled (not rigid)"
        elif r == 6:
            doc["camera_to_world"] = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
            what = "camera_to_world 3x3"
        elif r == 7:
            kk = [doc["fx"], 0, doc["cx"], 0, doc["fy"], doc["cy"], 0, 0, 1]
            doc = {"width": doc["width"], "height": doc["height"], "intrinsic_matrix": kk}
            what = "Open3D intrinsic_matrix row-major"
        elif r == 8:
            text = json.dumps(doc)[: int(rng.integers(1, 60))]
            what = "truncated JSON"
        elif r == 9:
            k = str(rng.choice(["width", "height"]))
            doc[k] = int(doc[k] * rng.choice([2, 3]))
            expect, what = (1, 2), f"{k} not the depth image's"
        elif r == 10:
            k = str(rng.choice(["depth_scale", "depth_trunc_m", "camera_to_world"]))
            del doc[k]
            expect, valid, what = OK, True, f"optional {k} removed (valid)"
        else:
            doc["fx"] = doc["fx"] * float(rng.uniform(0.9, 1.1))
            expect, valid, what = OK, True, "fx changed (valid)"
        cdir = d / f"cam{i}"
        cdir.mkdir()
        p = cdir / "camera.json"
        p.write_text(text if text is not None else json.dumps(doc))
        frame = seeds["frame"]
        cases.append(Case("camera.json", what, ["ingest", "--depth",
                     str(frame / "depth.png"), "--camera", str(p), "-o", str(out)],
                     expect, valid, out))  # fmt: skip
    return cases


def cloud_cases(rng, seeds, d: Path, n: int) -> list[Case]:
    out = d / "out_cloud"
    cases = []
    for i in range(n):
        pts = seeds["points"] + rng.normal(0, 1e-3, seeds["points"].shape)
        fmt = ["ply_ascii", "ply_binary", "pcd_ascii", "pcd_binary", "pcd_compressed"][
            i % 5
        ]
        r = int(rng.integers(8))
        valid, expect = False, DATA
        ext = ".ply" if fmt.startswith("ply") else ".pcd"
        if fmt == "pcd_compressed":
            data = seeds["compressed_pcd"]
            start = data.index(b"binary_compressed\n") + len(b"binary_compressed\n")
            if r <= 2:
                data = data[: len(data) - int(rng.integers(1, len(data) - start))]
                what = "truncated compressed data"
            elif r <= 4:
                k = len(seeds["points"]) + int(rng.choice([-1, 1, 7]))
                data = data.replace(
                    f"POINTS {len(seeds['points'])}\n".encode(), f"POINTS {k}\n".encode()
                ).replace(b"WIDTH 60\n", f"WIDTH {k}\n".encode())
                what = "POINTS changed"
            elif r <= 6:
                b = bytearray(data)
                word = int(rng.integers(1, 10**6)).to_bytes(4, "little")
                b[start + 4 : start + 8] = word
                data, what = bytes(b), "uncompressed size word changed"
            else:
                valid, expect, what = True, OK, "valid compressed cloud"
        elif fmt.endswith("ascii"):
            text = ascii_ply(pts) if ext == ".ply" else pcd(pts, "ascii").decode()
            lines = text.split("\n")
            first = next(k for k, ln in enumerate(lines) if ln.startswith(
                ("end_header", "DATA"))) + 1  # fmt: skip
            row = first + int(rng.integers(len(pts)))
            toks = lines[row].split()
            if r <= 2:
                toks[int(rng.integers(3))] = str(rng.choice(BAD_TOKENS))
                lines[row], what = " ".join(toks), f"bad token in line {row + 1}"
            elif r == 3:
                lines[row], what = " ".join(toks[:2]), "row with 2 values"
            elif r == 4:
                lines[row], what = " ".join(toks + ["1.0"]), "row with 4 values"
            elif r == 5:
                lines, what = lines[:row], "truncated rows"
            elif r == 6:
                lines.insert(row, lines[row])
                what = "extra row"
            else:
                valid, expect, what = True, OK, "valid ascii cloud"
            data = "\n".join(lines).encode()
        else:
            data = binary_ply(pts) if ext == ".ply" else pcd(pts, "binary")
            nbytes = len(pts) * 12
            if r <= 1:
                data = data[: len(data) - int(rng.integers(1, nbytes))]
                what = "truncated binary data"
            elif r == 2:
                data = data + bytes(int(rng.integers(1, 40)))
                what = "trailing bytes"
            elif r in (3, 4):
                bad = pts.copy()
                bad[int(rng.integers(len(pts))), int(rng.integers(3))] = rng.choice(
                    [np.inf, -np.inf, np.nan])  # fmt: skip
                data = binary_ply(bad) if ext == ".ply" else pcd(bad, "binary")
                what = "non-finite binary value"
            elif r == 5:
                k = len(pts) + int(rng.choice([-1, 1, 1000]))
                data = binary_ply(pts, k) if ext == ".ply" else pcd(pts, "binary", k)
                what = "count mismatch"
            elif r == 6:
                data = data.replace(b"property float z\n", b"property float q\n").replace(
                    b"FIELDS x y z", b"FIELDS x y w")  # fmt: skip
                what = "no z property"
            else:
                valid, expect, what = True, OK, "valid binary cloud"
        cdir = d / f"cloud{i}"
        cdir.mkdir()
        p = cdir / f"c{ext}"
        p.write_bytes(data)
        cases.append(Case(fmt, what, ["ingest", str(p), "-o", str(out)], expect,
                          valid, out))  # fmt: skip
    return cases


def _hull_mutation(rng, doc: dict) -> tuple[str, bool]:
    hs = doc["hulls"]
    h = hs[int(rng.integers(len(hs)))]
    r = int(rng.integers(16))
    if r == 0:
        hs[1]["id"] = hs[0]["id"]
        return "duplicate id", False
    if r == 1:
        h["planes"][int(rng.integers(len(h["planes"])))][3] -= float(
            rng.uniform(1e-5, 0.1)
        )
        return "plane shifted outward", False
    if r == 2:
        h["planes"][int(rng.integers(len(h["planes"])))][3] += float(
            rng.uniform(1e-5, 0.01)
        )
        return "plane shifted inward", False
    if r == 3:
        h["planes"].pop(int(rng.integers(len(h["planes"]))))
        return "plane dropped", False
    if r == 4:
        c = np.mean(h["vertices"], axis=0)
        h["vertices"].append((c + rng.normal(0, 1, 3) * 0.3).tolist())
        return "vertex outside", False
    if r == 5:
        h["vertices"].append(np.mean(h["vertices"], axis=0).tolist())
        return "interior vertex", False
    if r == 6:
        k = int(rng.integers(len(h["faces"])))
        h["faces"][k] = h["faces"][k][::-1]
        return "face flipped inward", False
    if r == 7:
        h["faces"][0][0] = len(h["vertices"]) + 3
        return "face index out of range", False
    if r == 8:
        h["vertices"][0][0] = str(rng.choice(["x", "1", ""]))
        return "string coordinate", False
    if r == 9:
        del h[str(rng.choice(["vertices", "planes", "faces", "id"]))]
        return "required key removed", False
    if r == 10:
        doc[str(rng.choice(["schema", "units"]))] = str(rng.choice(["mm", "v2", ""]))
        return "schema/units changed", False
    if r == 11:
        h["planes"][0] = [2 * x for x in h["planes"][0]]
        return "non-unit normal", False
    if r == 12:
        h["vertices"] = (np.array(h["vertices"]) * 1e155).tolist()
        return "huge coordinates", False
    if r == 13:
        h["vertices"] = h["vertices"][:3]
        return "three vertices", False
    if r == 14:
        doc["extra_key"] = {"note": "x"}
        return "extra top-level key (valid)", True
    hs.reverse()
    return "hulls reordered (valid)", True


def hulls_cases(rng, seeds, d: Path, n: int) -> list[Case]:
    cases = []
    out = d / "out_hulls.obj"
    for i in range(n):
        doc = json.loads(json.dumps(seeds["hulls"]))
        text = None
        if rng.random() < 0.08:
            text = json.dumps(doc)[: int(rng.integers(1, 200))]
            what, valid = "truncated JSON", False
        elif rng.random() < 0.05:
            doc["hulls"][0]["vertices"][0][0] = float("nan")
            what, valid = "NaN coordinate", False
        else:
            what, valid = _hull_mutation(rng, doc)
        p = d / f"hulls{i}.json"
        p.write_text(text if text is not None else json.dumps(doc))
        if i % 2:
            args = ["check", str(p), "--sphere", "0.05,0.1,0.3,0.01"]
            cases.append(Case("hulls.json", what, args, CHECK_OK if valid else DATA,
                              valid))  # fmt: skip
        else:
            args = ["export", str(p), "--format", "obj", "-o", str(out)]
            cases.append(
                Case("hulls.json", what, args, OK if valid else DATA, valid, out)
            )
    return cases


def points_cases(rng, seeds, d: Path, n: int) -> list[Case]:
    hp = str(seeds["hulls_path"])
    cases = []
    for i in range(n):
        pts = rng.uniform(-0.2, 0.6, (8, 3))
        rows = [",".join(f"{v:.5f}" for v in p) for p in pts]
        r = int(rng.integers(10))
        ext, valid = ".csv", False
        if r <= 2:
            k = int(rng.integers(1, len(rows)))
            t = rows[k].split(",")
            t[int(rng.integers(3))] = str(rng.choice(BAD_TOKENS[:-1]))
            rows[k] = ",".join(t)
            what = "bad token"
        elif r == 3:
            rows[int(rng.integers(len(rows)))] += ",1.0"
            what = "four columns"
        elif r == 4:
            rows[int(rng.integers(1, len(rows)))] = "1.0,2.0"
            what = "two columns"
        elif r == 5:
            rows = ["x,y,z"]
            what = "header only"
        elif r == 6:
            rows[int(rng.integers(len(rows)))] = "1e200,0,0"
            what = "huge coordinate"
        elif r == 7:
            ext = ".npy"
            what = str(rng.choice(["nan", "shape", "dtype", "truncated"]))
        elif r == 8:
            rows = ["x,y,z", "# comment", ""] + rows
            what, valid = "header, comment, blank (valid)", True
        else:
            what, valid = "plain rows (valid)", True
        p = d / f"pts{i}{ext}"
        if ext == ".npy":
            arr = pts.copy()
            if what == "nan":
                arr[2, 1] = np.nan
            elif what == "shape":
                arr = arr[:, :2]
            elif what == "dtype":
                arr = np.array([["a", "b", "c"]])
            np.save(p, arr)
            if what == "truncated":
                p.write_bytes(p.read_bytes()[:100])
            what = f"npy {what}"
        else:
            p.write_text("\n".join(rows) + "\n")
        cases.append(Case("points", what, ["check", hp, "--points", str(p)],
                          CHECK_OK if valid else DATA, valid))  # fmt: skip
    return cases


def _bad_values(tp, name: str) -> list[tuple[object, bool]]:
    """(value, invalid?) replacements for a config field of annotation `tp`."""
    s = str(tp)
    if "bool" in s:
        return [("yes", True), (1, True), (0.5, True), (True, False)]
    if "tuple" in s:
        return [([1.0], True), (["a", "b", "c"], True), ("1,2,3", True)]
    if "str" in s:
        return [(5, True), (True, True), ("no-such-choice", True)]
    out: list[tuple[object, bool]] = [("five", True), (True, True), ([1], True)]
    if "int" in s:
        out.append((10.5, True))
    rng_spec = _FILTER_RANGES.get(name)
    if rng_spec is not None and rng_spec.lo is not None:
        out.append((rng_spec.lo - 1.0 if "int" in s else -0.5, True))
    return out


def recipe_cases(rng, seeds, d: Path, n: int) -> list[Case]:
    import typing

    frame = seeds["frame"]
    specs = []
    for table, cls in (("filter", FilterConfig), ("segment", SegmentConfig)):
        for f in dataclasses.fields(cls):
            tp = typing.get_type_hints(cls)[f.name]
            for v, bad in _bad_values(tp, f.name if table == "filter" else ""):
                if bad and not (f.name in ("method", "completion") or "str" not in str(
                        tp) or v != "no-such-choice"):  # fmt: skip
                    continue  # free strings: any string is valid
                if bad:
                    specs.append((table, f.name, v))
    extra = [
        ("filter", "voxel_sise_m", 0.01), ("segment", "methd", "wcseg"),
        ("replay", "demo", "box-botle"), ("replay", "controllers", ["slidng"]),
        ("replay", "controllers", "sliding"), ("replay", "gifs", "some"),
        ("replay", "speed", 1), ("output", "preview", "yes"), ("output", "dir", 5),
        ("output", "formats", ["stl"]), ("input", "frame", 5), ("input", "pcd", "x"),
        ("filter", "min_depth_m", 3.0), ("filter", "workspace_min_m", [0, 0, 0]),
        ("segment", "tau", 1.5), ("segment", "max_vertices", 4), ("ingest", "intrinsics",
        [500, 500, 320]), ("ingest", "depth_scale", 0), ("replya", "demo", "box-bottle"),
    ]  # fmt: skip
    specs += extra
    cases = []
    out = d / "out_recipe"
    for i in range(n):
        table, key, v = specs[int(rng.integers(len(specs)))]
        tables = {"input": {"frame": str(frame)}, "output": {"dir": str(out)}}
        tables.setdefault(table, {})[key] = v
        if key == "min_depth_m":
            tables["filter"]["max_depth_m"] = 1.0
        lines = []
        for t, kv in tables.items():
            lines.append(f"[{t}]")
            lines += [f"{k} = {json.dumps(x)}" for k, x in kv.items()]
        text = "\n".join(lines) + "\n"
        if rng.random() < 0.05:
            text = text[: int(rng.integers(1, len(text)))] + '"\n[['
            what = "broken TOML"
        else:
            what = f"[{table}] {key} = {v!r}"
        p = d / f"recipe{i}.toml"
        p.write_text(text)
        cases.append(Case("recipe", what, ["run", str(p)], CONFIG, False, out))
    return cases


def option_cases(rng, seeds, d: Path, n: int) -> list[Case]:
    specs: list[tuple[list[str], str, tuple[int, ...], bool]] = []
    missing = str(d / "missing.npz")
    for f in dataclasses.fields(FilterConfig):
        opt = "--" + f.name.replace("_", "-")
        s = str(f.type)
        if "bool" in s:
            continue
        vals = (
            ["abc", "nan", "inf", ""] if "tuple" not in s else ["1,2", "a,b,c", "1,nan,3"]
        )
        if "int" in s and "tuple" not in s:
            vals.append("2.5")
        spec = _FILTER_RANGES.get(f.name)
        if spec is not None and spec.lo is not None:
            vals.append(str(int(spec.lo) - 1) if "int" in s else "-0.5")
        for v in vals:
            specs.append((["filter", missing, "-o", str(d / "o"), opt, v], f"{opt} {v}",
                          CONFIG, False))  # fmt: skip
    for opt, v in [("--tau", "0"), ("--tau", "2"), ("--method", "x"), ("--max-vertices",
                   "3"), ("--normal-k", "0"), ("--completion", "bad")]:  # fmt: skip
        specs.append((["segment", missing, "-o", str(d / "o"), opt, v], f"{opt} {v}",
                      CONFIG, False))  # fmt: skip
    hp = str(seeds["hulls_path"])
    for args in (["--sphere", "1,2"], ["--sphere", "a,b,c,d"], ["--sphere", "0,0,0,-1"],
                 ["--capsule", "1,2,3"], ["--activation-m", "-1", "--sphere", "0,0,0,1"],
                 ["--activation-m", "nan", "--sphere", "0,0,0,1"], ["--backend", "x",
                 "--sphere", "0,0,0,1"], ["--sphere", "1e300,0,0,1"], [],
                 ["--robot", "jaco"], ["--q", "1,2"]):  # fmt: skip
        specs.append((["check", hp, *args], f"check {' '.join(args)}", CONFIG, False))
    for opt, v in [("--width", "0"), ("--fx", "-1"), ("--noise", "x"), ("--frames", "0"),
                   ("--flying-pixel-prob", "2"), ("--eye-m", "1,2")]:  # fmt: skip
        specs.append((["synth", "-o", str(d / "s"), opt, v], f"synth {opt} {v}", CONFIG,
                      False))  # fmt: skip
    frame = str(seeds["frame"])
    bad_ingest = [
        ("--depth-scale", "0"),
        ("--depth-scale", "-5"),
        ("--intrinsics", "1,2,3"),
        ("--intrinsics", "0,0,1,1"),
        ("--depth-scale", "nan"),
    ]
    for opt, v in bad_ingest:
        specs.append((["ingest", frame, "-o", str(d / "o"), opt, v], f"ingest {opt} {v}",
                      CONFIG, False))  # fmt: skip
    specs.append((["filter", missing, "-o", str(d / "o"), "--grid-stride", "3"],
                  "valid option, missing input", DATA, False))  # fmt: skip
    cases = []
    for i in range(n):
        args, what, expect, valid = specs[i % len(specs)]
        cases.append(Case("cli option", what, list(args), expect, valid))
    return cases
