"""Hull sets written by our own writer are read back by our own checks.

`write_hulls` rounds vertices to 1e-9 m. Where two hull vertices lie a fraction of a
micrometre apart, the rounded vertices' own hull has a sliver facet whose normal the
stored planes do not repeat; such a facet is no inconsistency (it bounds nothing), and
read_hulls must not refuse the file (it made batch frames fail). A hull really missing
a facet is still refused.
"""

from __future__ import annotations

import numpy as np
import pytest

from kinect2hull.errors import DataError
from kinect2hull.exchange.hulls_json import read_hulls, write_hulls
from kinect2hull.hulls import Hull, hull_from_points


def test_hulls_with_near_duplicate_vertices_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    hulls = []
    for i in range(100):
        pts = rng.normal(size=(40, 3)) * 0.05 + [0.5, 0.1, 0.1]
        extra = pts[rng.integers(40)] + rng.normal(size=3) * 2e-7
        hulls.append(hull_from_points(np.vstack([pts, extra]), f"h{i}", i))
    write_hulls(tmp_path / "hulls.json", hulls)
    back, _ = read_hulls(tmp_path / "hulls.json")
    assert [h.id for h in back] == [h.id for h in hulls]
    for a, b in zip(hulls, back, strict=True):
        assert np.allclose(a.vertices, b.vertices, atol=1e-9)


def test_a_missing_side_facet_is_still_refused(tmp_path):
    # a 2 mm thin slab with its +x side dropped from its planes: that facet is only
    # 2 mm wide, so the check must still see it missing
    c = np.array(np.meshgrid([0, 0.2], [0, 0.2], [0, 2e-3])).reshape(3, -1).T
    h = hull_from_points(c.astype(float), "thin", 0)
    assert len(h.planes) == 6
    keep = np.arange(6) != int(np.argmax(h.planes[:, 0]))
    bad = Hull(
        id=h.id, object=h.object, vertices=h.vertices, faces=h.faces,
        planes=h.planes[keep], centroid=h.centroid, volume_m3=h.volume_m3,
        n_points=h.n_points, meta=h.meta,
    )  # fmt: skip
    write_hulls(tmp_path / "bad.json", [bad])
    with pytest.raises(DataError, match="do not bound the hull"):
        read_hulls(tmp_path / "bad.json")
