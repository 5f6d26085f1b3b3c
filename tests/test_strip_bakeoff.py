"""The strip bake-off's probes (`evaluation.diagnostics.strip_bakeoff`) on training strips."""

from __future__ import annotations

import json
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


def test_the_crease_of_a_drawn_fold():
    # lower layer on z = 0 from 0 to 0.2 m, a half circle of radius 2 mm, the upper layer at 4 mm back to 0.05 m
    lower = np.c_[np.linspace(0, 0.2, 101), np.zeros(101), np.zeros(101)]
    a = np.linspace(-np.pi / 2, np.pi / 2, 21)[1:-1]
    bend = np.c_[0.2 + 0.002 * np.cos(a), np.zeros(19), 0.002 + 0.002 * np.sin(a)]
    upper = np.c_[np.linspace(0.2, 0.05, 76), np.zeros(76), np.full(76, 0.004)]
    loop, gap = sb.crease(np.r_[lower, bend, upper])
    assert loop == pytest.approx(0.004) and gap == pytest.approx(0.004)


def test_the_flex_strip_shows_fig_6_3_on_a_training_strip_buckles_and_repeats_itself_and_evaluation_seeds_are_refused(tmp_path):
    res = sb.run("mujoco", strips=1, seed=3, workers=2, trajectory=False, paths=("triangular", "circular"))
    paths = [r for r in res["rows"] if r["probe"] == "path" and not r["repeat"]]
    assert [r["path"] for r in paths] == ["triangular", "circular"] and all(r["seed"] == 3 for r in res["rows"])
    assert len({r["strip_length_m"] for r in paths}) == 1  # the same strip under every path
    for r in paths:
        assert r["contact"] and math.isfinite(r["d_first_contact_m"]) and r["failure"] is None, r
        assert 0.002 < r["layer_gap_m"] < 0.006 and r["simulated_s"] > 3
    s = res["summary"]
    assert s["paths"]["triangular"]["short_share"] == 1 and s["paths"]["circular"]["over_share"] == 1  # fig. 6.3
    assert s["buckles_under_push"] and s["push"]["peak_compression_max"] < 0.03 and s["deterministic"]
    assert s["shows_fig_6_3"] and s["label_segments"] == 80
    again = sb.run("mujoco", strips=1, seed=3, workers=1, probes=("push",), keep=res["rows"])  # the folds kept, the push rerun
    assert [r for r in again["rows"] if r["probe"] == "path"] == [r for r in res["rows"] if r["probe"] == "path"]
    assert [r for r in again["rows"] if r["probe"] == "push"] == [r for r in res["rows"] if r["probe"] == "push"]  # the same bytes
    (tmp_path / "mujoco.json").write_text(json.dumps(res))
    m = sb.build(tmp_path, {"task": sb.TASK, "config": {"name": sb.TASK}})
    assert m["choice"] == "mujoco" and (tmp_path / "tables.md").exists() and (tmp_path / "folds.png").exists()
    assert "| mujoco | circular | 1 of 1 |" in (tmp_path / "tables.md").read_text()
    with pytest.raises(ValueError, match="training range"):
        sb.run("mujoco", strips=2, seed=999_999)
    with pytest.raises(ValueError, match="candidate"):
        sb.run("bullet", strips=1)
    with pytest.raises(ValueError, match="paths"):
        sb.run("mujoco", strips=1, paths=("zigzag",))
    with pytest.raises(ValueError, match="probes"):
        sb.run("mujoco", strips=1, probes=("bend",))


@pytest.mark.slow
def test_the_probes_on_two_strips_of_each_candidate_and_the_report(tmp_path):
    for c in sb.CANDIDATES:
        res = sb.run(c, strips=2, seed=5, workers=2)
        assert res["summary"]["deterministic"] and res["summary"]["trajectory"]["frames"] == 251
        (tmp_path / f"{c}.json").write_text(json.dumps(res))
    m = sb.build(tmp_path, {"task": sb.TASK, "config": {"name": sb.TASK}})
    assert set(m["candidates"]) == set(sb.CANDIDATES) and (tmp_path / "tables.md").exists() and (tmp_path / "folds.png").exists()
    assert m["candidates"]["mujoco"]["summary"]["shows_fig_6_3"]
