"""The strip bake-off's probes (`evaluation.diagnostics.strip_bakeoff`) on one training strip."""

from __future__ import annotations

import math

import numpy as np
import pytest

from evaluation.diagnostics import strip_bakeoff as sb


def test_the_four_paths_start_at_the_grasp_and_end_above_the_fixed_end():
    params = {"path_alpha": 1.1, "path_beta": 1.0, "path_waypoints": 4.0}
    for kind in sb.PATHS:
        poly = sb.polyline(kind, 0.4, params, 0.006)
        assert np.allclose(poly[0], [0.4, 0, 0]) and np.allclose(poly[-1], [0, 0, 0.006], atol=1e-9), kind
        assert poly[:, 2].max() > 0.05 and np.all(np.isfinite(poly)), kind
    with pytest.raises(ValueError, match="kind"):
        sb.polyline("spiral", 0.4, params, 0.006)


def test_the_probes_run_on_a_training_strip_and_refuse_evaluation_seeds():
    res = sb.run(strips=1, seed=3, workers=2)
    paths = [r for r in res["rows"] if r["probe"] == "path"]
    assert [r["path"] for r in paths] == list(sb.PATHS) and all(r["seed"] == 3 for r in res["rows"])
    assert len({r["strip_length_m"] for r in paths}) == 1  # the same strip under every path
    for r in paths:
        assert r["contact"] is False or math.isfinite(r["d_first_contact_m"])
    (push,) = [r for r in res["rows"] if r["probe"] == "push"]
    assert 0 <= push["peak_compression"] < 0.2 and push["peak_height_m"] >= 0
    assert set(res["summary"]) == {*sb.PATHS, "push"}
    with pytest.raises(ValueError, match="training range"):
        sb.run(strips=2, seed=999_999)
