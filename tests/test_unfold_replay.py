"""Garment outlines and meshes, the simulated unfolding scene and the replay harness."""

from __future__ import annotations

import numpy as np
import pytest

from evaluation.harness import pool_map
from evaluation.unfold.metrics import stage_table
from evaluation.unfold.trials import TrialSpec, run_one, trial_specs
from synth.replay.garments import CATEGORIES, _simple, draw_garment
from synth.replay.unfold import SceneConfig, UnfoldWorld


@pytest.mark.parametrize("category", CATEGORIES)
def test_outlines_are_simple_polygons_and_meshes_cover_them(category):
    for seed in range(6):
        g = draw_garment(category, np.random.default_rng(seed), max_edge=0.05)
        assert _simple(g.outline) and g.area > 0.1
        e1 = g.vertices[g.triangles[:, 1]] - g.vertices[g.triangles[:, 0]]
        e2 = g.vertices[g.triangles[:, 2]] - g.vertices[g.triangles[:, 0]]
        cross = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
        assert (cross > 0).all()  # counter-clockwise, no degenerate triangle
        assert 0.5 * cross.sum() == pytest.approx(g.area, rel=1e-6)
        edges = np.linalg.norm(np.concatenate([e1, e2]), axis=1)
        assert edges.max() < 0.05 * 1.6
    with pytest.raises(ValueError, match="category must be one of"):
        draw_garment("sock", np.random.default_rng(0))


def test_hoodie_is_dark_and_unsaturated_others_are_coloured():
    import cv2

    for c in CATEGORIES:
        rgb = draw_garment(c, np.random.default_rng(0)).colour
        s, v = cv2.cvtColor(rgb.reshape(1, 1, 3), cv2.COLOR_RGB2HSV)[0, 0, 1:]
        if c == "hoodie":
            assert v <= 70 and s <= 70
        else:
            assert s >= 80


def test_fold_hides_area_and_layer_map_counts_the_flap_twice():
    g = draw_garment("skirt", np.random.default_rng(1), max_edge=0.05)
    with UnfoldWorld(g, SceneConfig()) as w:
        w.settle(0.3)
        flat = w.coverage()
        assert flat == pytest.approx(1.0, abs=0.03)  # the rasterised top view matches the outline's area
        res = 0.005
        T = np.array([[res, 0, -0.6], [0, res, -0.6], [0, 0, 1.0]])
        layers = w.layer_map(T, (240, 240))
        assert layers.max() == 1 and layers.sum() * res**2 == pytest.approx(g.area, rel=0.05)
        w.fold(0.0, 0.35)
        x = w.nodes()
        assert np.isfinite(x).all() and x[:, 2].min() > -1e-3  # nothing through the table
        folded = w.coverage()
        assert 0.6 < folded < 0.9 * flat
        layers = w.layer_map(T, (240, 240))
        # area conserved, less what stands up in the crease loop (its triangles project smaller)
        assert layers.max() >= 2 and 0.88 * g.area < layers.sum() * res**2 <= 1.01 * g.area


def test_trial_runs_are_deterministic_in_fresh_processes_and_tables_count_them():
    spec = TrialSpec("skirt", 0, "colour", "ours", 0, 1)
    rows = list(pool_map(run_one, [(spec, SceneConfig(), False)] * 2, 2))
    a, b = (dict(r) for r in rows)
    for r in (a, b):
        r.pop("seconds")
    assert a == b
    assert a["success"]["segmentation"] and a["coverage_folded"] < a["coverage_flat"]
    assert len(a["observations"]) in (a["actions"], a["actions"] + 1)  # one per plan; none after the last action's success
    assert a["observations"][0]["garment_area_m2"] > 0.05 and 0 < a["observations"][0]["highest_region_share"] < 1
    tab = stage_table([a], ["skirt"])
    assert set(tab) == {"trials", "physics failures (excluded)", "segmentation", "clustering", "pick_place", "unfolded"}
    assert tab["segmentation"] == [100.0, 100.0] and tab["physics failures (excluded)"] == [0, 0]
    assert tab["trials"] == [1, 1]
    specs = trial_specs(["skirt", "polo"], 5, ["colour", "3d"], ["thesis", "ours"], 0)
    assert len(specs) == 2 * 5 * 2 * 2 and [s.folds for s in specs[::8]] == [1, 1, 1, 2, 2]
    assert [s.category for s in specs[:8:4]] == ["skirt", "polo"]  # index-major: balanced when stopped early


def test_coverage_table_means_over_the_valid_trials():
    from evaluation.unfold.metrics import coverage_table
    from evaluation.unfold.report import coverage_table as coverage_md

    def row(method, folded, after, reason="", error=""):
        return {"spec": {"method": method, "variant": "3d"}, "coverage_flat": 2.0, "coverage_folded": folded,
                "coverage_after": after, "actions": len(after), "plan_reason": reason, "error": error}  # fmt: skip

    rows = [row("ours", 1.2, [1.6, 1.4]), row("ours", 1.0, [], "place point [1.2, 0.0] m is off the table: action refused"),
            row("ours", 1.0, [1.8], "no layer step: ..."), row("ours", 0.2, [], error="PhysicsFailure: explosion")]  # fmt: skip
    (t,) = coverage_table(rows, ["ours", "thesis"], ["3d", "colour"])
    assert t["trials"] == 3 and t["folded"] == pytest.approx((0.6 + 0.5 + 0.5) / 3)
    assert t["after_first"] == pytest.approx((0.8 + 0.9) / 2) and t["end"] == pytest.approx((0.7 + 0.5 + 0.9) / 3)
    assert (t["actions"], t["plan_unfolded"], t["off_table"], t["other_errors"]) == (1.0, 1, 1, 0)
    assert "| ours | 3d | 3 | 0.53 | 0.85 | 0.70 | 1.0 | 1 | 1 | 0 |" in coverage_md([t]).markdown()


def _evaluate(tmp_path, *overrides):
    from conftest import compose_evaluate

    from evaluation.unfold.trials import run

    return run(compose_evaluate("unfold", tmp_path, *overrides))


def test_harness_rejects_unknown_categories_variants_and_methods(tmp_path):
    for bad, match in (("unfold.categories=[sock]", "categories"), ("unfold.variants=[lidar]", "variants"),
                       ("unfold.methods=[magic]", "methods")):  # fmt: skip
        with pytest.raises(ValueError, match=match):
            _evaluate(tmp_path, bad)


@pytest.mark.slow
def test_harness_writes_the_tables_and_overlays_and_resumes(tmp_path):
    import json

    args = ["unfold.categories=[skirt]", "unfold.trials_7_3=1", "unfold.trials_7_4=0", "unfold.workers=2"]
    _evaluate(tmp_path, *args)
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert (tmp_path / "index.html").exists() and (tmp_path / "overlays.png").exists()
    assert set(m["tables"]) == {"7.3/colour/thesis", "7.3/colour/ours", "7.3/3d/thesis", "7.3/3d/ours"}
    assert [(t["method"], t["variant"]) for t in m["coverage"]] == [("thesis", "colour"), ("thesis", "3d"), ("ours", "colour"),
                                                                     ("ours", "3d")]  # fmt: skip
    lines = (tmp_path / "trials.jsonl").read_text().splitlines()
    assert len(lines) == 4
    _evaluate(tmp_path, *args, "unfold.overlays=false")  # everything done: nothing re-run
    assert (tmp_path / "trials.jsonl").read_text().splitlines() == lines


def test_stage_table_shows_the_thesis_values_of_the_categories_run():
    from evaluation.unfold.metrics import THESIS_TABLE_7_3
    from evaluation.unfold.report import stage_table as render

    ours = {"segmentation": [100.0, 50.0, 75.0]}
    t = render("t", ours, THESIS_TABLE_7_3["colour"], ["pants", "hoodie"])
    assert t.rows == [["segmentation", 100.0, 50.0, 75.0], ["segmentation, thesis (real robot)", 80, 20, 83.3]]
