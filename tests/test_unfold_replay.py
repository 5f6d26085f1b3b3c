"""Garment outlines and meshes, the simulated unfolding scene and the replay harness."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from evaluation.harness import pool_map
from evaluation.unfold.metrics import stage_table
from evaluation.unfold.trials import TrialSpec, fold_counts, run_one, trial_specs
from synth.replay.garments import CATEGORIES, _simple, draw_garment, refine_near
from synth.replay.unfold import FlexUnfoldWorld, SceneConfig, UnfoldWorld, crease_distance, ideal_folds, make_world

FLEX = dataclasses.replace(SceneConfig(), engine="mujoco", max_edge=0.05)
PYBULLET = SceneConfig(engine="pybullet")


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


def _areas(v, t):
    e1, e2 = v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]]
    return 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])


def test_a_mesh_refined_along_a_line_is_fine_there_coarse_elsewhere_and_covers_the_same_outline():
    g = draw_garment("pants", np.random.default_rng(3), max_edge=0.05)  # concave: two legs
    v, t = refine_near(g.vertices, g.triangles, lambda c: np.abs(c[:, 1] - 0.1), 0.01, 0.02, 0.05)
    a = _areas(v, t)
    assert (a > 0).all() and a.sum() == pytest.approx(g.area, rel=1e-9)  # the gap between the legs stays out
    centre = np.abs(v[t].mean(axis=1)[:, 1] - 0.1)
    edge = np.sqrt(4 * a / np.sqrt(3))  # the equilateral edge of each triangle's area
    assert edge[centre < 0.015].max() < 0.012 and np.median(edge[centre > 0.1]) > 0.03
    assert len(v) > 2 * len(g.vertices)
    with pytest.raises(ValueError, match="fine_edge must be in"):
        refine_near(g.vertices, g.triangles, lambda c: c[:, 0], 0.08, 0.02, 0.05)


def test_predicted_creases_are_the_ideal_folds_lines_in_the_garment():
    square = np.array([[x, y] for x in np.linspace(-0.2, 0.2, 41) for y in np.linspace(-0.2, 0.2, 41)])
    (n1, s1), (n2, s2) = ideal_folds(square, [(0.0, 0.25), (90.0, 0.5)])
    assert n1 == pytest.approx([1, 0]) and s1 == pytest.approx(0.1)  # a quarter of x's 0.4 m extent beyond x = 0.1
    assert n2 == pytest.approx([0, 1], abs=1e-12) and s2 == pytest.approx(0.0)  # the folded square still spans y -0.2..0.2
    d = crease_distance(square, [(0.0, 0.25), (90.0, 0.5)])
    pts = np.array([[0.1, 0.15], [0.15, 0.0], [-0.1, 0.05], [0.18, 0.02]])
    # on the first crease; on the second; 5 cm from the second; (0.18, 0.02) lands at (0.02, 0.02) after the first fold
    assert d(pts) == pytest.approx([0.0, 0.0, 0.05, 0.02])
    with pytest.raises(ValueError, match="crease_edge must be"):
        SceneConfig(crease_edge=0.2)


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
    with UnfoldWorld(g, PYBULLET) as w:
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


def test_the_mujoco_garment_folds_flat_and_unfolds_by_a_pinch_of_the_top_layer():
    g = draw_garment("skirt", np.random.default_rng(1), max_edge=0.05)
    with make_world(g, FLEX) as w:
        assert isinstance(w, FlexUnfoldWorld)
        w.settle(0.2)
        flat = w.coverage()
        assert flat == pytest.approx(1.0, abs=0.03)
        line = w.fold(0.0, 0.35)
        x = w.nodes()
        r = FLEX.flex_radius
        far = line["flap_nodes"][x[line["flap_nodes"], 0] < line["line_offset_m"] - 0.1]  # the flap away from the crease
        assert len(far) and np.median(x[far, 2]) == pytest.approx(3 * r, abs=1e-3)  # flat on the lower layer
        folded = w.coverage()
        assert 0.6 < folded < 0.9 * flat
        # the rendered surface is the cloth's top: a single layer 2 radii up, the flap 4
        _, depth = w.render(w.top_pose())
        z = FLEX.camera_height - depth[depth > 0]
        assert np.percentile(z, 5) == pytest.approx(0.0, abs=1e-3)  # the table
        assert (np.abs(z - 4 * r) < 1e-3).sum() > 1000
        mid = far[np.abs(x[far, 1] - np.median(x[line["flap_nodes"], 1])) < 0.06]
        pick = x[mid[np.argmin(x[mid, 0])]]  # the middle of the flap's free edge
        held = w.grasp_top(pick)
        assert len(held) and np.isin(held, line["flap_nodes"]).all()  # the top layer only
        place = np.array([2 * line["line_offset_m"] - pick[0], pick[1]])
        lower = np.setdiff1d(np.flatnonzero(x[:, 0] < line["line_offset_m"] - 0.1), line["flap_nodes"])
        w.unfold_action(pick, place, "trapezoidal")
        moved = np.linalg.norm(w.nodes()[lower, :2] - x[lower, :2], axis=1)
        assert np.median(moved) < 0.01  # the lower layer stays
        assert w.coverage() > folded + 0.02


def test_a_mujoco_trial_gives_the_same_row_twice():
    spec = TrialSpec("skirt", 1, "colour", "ours", 0, 1)
    a, b = (dict(r) for r in pool_map(run_one, [(spec, FLEX, False, "trapezoidal", 1)] * 2, 2))
    for r in (a, b):
        r.pop("seconds")
    assert a == b and not a["error"]


def test_trial_runs_are_deterministic_in_fresh_processes_and_tables_count_them():
    spec = TrialSpec("skirt", 0, "colour", "ours", 0, 1)
    rows = list(pool_map(run_one, [(spec, PYBULLET, False, "trapezoidal", 3)] * 2, 2))
    a, b = (dict(r) for r in rows)
    for r in (a, b):
        r.pop("seconds")
    assert a == b
    assert a["success"]["segmentation"] and a["coverage_folded"] < a["coverage_flat"]
    assert len(a["observations"]) in (a["actions"], a["actions"] + 1)  # one per plan
    assert a["observations"][0]["garment_area_m2"] > 0.05 and 0 < a["observations"][0]["highest_region_share"] < 1
    assert a["stop"] in ("plan: unfolded", "plan: no fold edge", "refused", "action limit", "physics failure")
    assert a["place_error_m"] is not None and a["success"]["pick_place"] == (a["pick_on_flap"] and a["place_error_m"] <= 0.05)
    tab = stage_table([a], ["skirt"])
    assert tab["columns"] == ["skirt", "all"]
    assert tab["segmentation"] == [100.0, 100.0] and tab["setup physics failures (excluded)"] == [0, 0]
    assert tab["trials"] == [1, 1] and tab["coverage_gain_first"][0] == pytest.approx(a["coverage_gain_first"], abs=1e-3)


def test_the_trial_mix_is_the_thesis_s():
    folds = fold_counts(5, 20)
    assert folds[:5] == [1, 1, 1, 2, 2]  # table 7.3: 3 single and 2 double folds
    assert folds.count(1) == 10 and folds.count(2) == 10  # table 7.4: 10 and 10
    assert fold_counts(5, 0) == [1, 1, 1, 2, 2] and fold_counts(10, 4)[:4] == [1, 1, 1, 2]
    specs = trial_specs(["skirt", "polo"], range(5), ["colour", "3d"], ["thesis", "ours"], 0, folds)
    assert len(specs) == 2 * 5 * 2 * 2 and [s.folds for s in specs[::8]] == [1, 1, 1, 2, 2]
    assert [s.category for s in specs[:8:4]] == ["skirt", "polo"]  # index-major: balanced when stopped early


def test_table_7_4_pools_the_thesis_categories_and_shows_the_hoodie_apart():
    def row(cat, pp, setup_fail=False, action_fail=False):
        return {"spec": {"category": cat}, "success": {"segmentation": True, "clustering": True, "pick_place": pp},
                "unfolded": pp and not action_fail, "coverage_gain_first": 0.5 if pp else 0.0,
                "error_phase": "setup" if setup_fail else ("action" if action_fail else "")}  # fmt: skip

    rows = [row("skirt", True), row("skirt", False), row("hoodie", True), row("hoodie", True, setup_fail=True),
            row("pants", True, action_fail=True)]  # fmt: skip
    tab = stage_table(rows, ["skirt", "pants", "hoodie"], ("skirt", "jacket", "pants", "polo", "robe"))
    assert tab["columns"] == ["skirt", "pants", "all", "hoodie"]
    assert tab["trials"] == [2, 1, 3, 1]  # the setup failure is excluded, the action failure counted
    assert tab["pick_place"] == [50.0, 100.0, pytest.approx(66.7), 100.0]
    assert tab["unfolded"] == [50.0, 0.0, pytest.approx(33.3), 100.0]
    assert tab["setup physics failures (excluded)"] == [0, 0, 0, 1] and tab["action physics failures (counted)"] == [0, 1, 1, 0]


def test_a_trial_stops_only_on_the_plan_s_decision_never_on_the_true_coverage(monkeypatch):
    """A fake world that is fully unfolded after the first action, and a plan that never says
    so: the trial must act until the action limit (the simulator's coverage never decides)."""
    import evaluation.unfold.trials as trials

    class World:
        def __init__(self, *a):
            self.cov = 0.5

        def __enter__(self):
            return self

        def __exit__(self, *a):
            return False

        def settle(self, *a):
            pass

        def coverage(self):
            return self.cov

        def fold(self, *a):
            self.cov = 0.5
            return {"normal_deg": 0.0, "line_offset_m": 0.0, "flap_nodes": np.arange(3)}

    class Plan:
        unfolded, reason, stages = False, "", {}

    def act(res, world, plan, wfi, scene, path):
        world.cov = 1.0  # unfolded by the first action
        res.actions += 1
        res.coverage_after.append(world.cov)
        return True

    monkeypatch.setattr(trials, "make_world", World)
    monkeypatch.setattr(trials, "observe", lambda *a: (Plan(), np.eye(4), {}))
    monkeypatch.setattr(trials, "_judge_first", lambda *a: None)
    monkeypatch.setattr(trials, "judge_pick_place", lambda *a: None)
    monkeypatch.setattr(trials, "_act", act)
    monkeypatch.setattr(trials, "draw_garment", lambda *a, **k: None)
    res, _, _ = trials.run_trial(TrialSpec("skirt", 0, "3d", "ours"), max_actions=3)
    assert res.actions == 3 and res.stop == "action limit" and res.unfolded
    Plan.unfolded, Plan.reason = True, "no layer step: ..."
    res, _, _ = trials.run_trial(TrialSpec("skirt", 0, "3d", "ours"), max_actions=3)
    assert res.actions == 0 and res.stop == "plan: unfolded"


def test_pick_and_place_is_judged_on_the_plan_s_output_against_the_scripted_fold():
    """Thesis 7.2.3 on a hand-made fold: the fold line x = 0.1 m (normal +x), flap nodes 0-1;
    a pick on the flap whose place is the pick's mirror passes; 6 cm off, or off the flap, fails."""
    from evaluation.unfold.trials import TrialResult, judge_pick_place, mirror_about

    line = {"normal_deg": 0.0, "line_offset_m": 0.1, "flap_nodes": np.array([0, 1])}
    assert mirror_about(np.array([0.05, 0.2, 0.0]), line) == pytest.approx([0.15, 0.2])

    class World:
        def grasp_top(self, p):
            return np.array([0, 1]) if p[0] < 0.1 else np.array([2, 3])

    class Plan:
        def __init__(self, pick, place):
            self.pick_px, self._pp = (0, 0), (np.asarray(pick, float), np.asarray(place, float))

        def pick_place_points(self):
            return self._pp

    def judge(pick, place):
        res = TrialResult(TrialSpec("skirt", 0, "3d", "ours"))
        judge_pick_place(res, World(), Plan(pick, place), np.eye(4), line)
        return res.pick_on_flap, round(res.place_error_m, 6)

    assert judge([0.05, 0.2, 0.01], [0.15, 0.2, 0.0]) == (True, 0.0)
    assert judge([0.05, 0.2, 0.01], [0.15, 0.26, 0.0]) == (True, 0.06)
    assert judge([0.12, 0.2, 0.01], [0.08, 0.2, 0.0]) == (False, 0.0)


def test_coverage_table_means_over_the_valid_trials():
    from evaluation.unfold.metrics import coverage_table
    from evaluation.unfold.report import coverage_table as coverage_md

    def row(method, folded, after, stop, phase=""):
        return {"spec": {"method": method, "variant": "3d"}, "coverage_flat": 2.0, "coverage_folded": folded,
                "coverage_after": after, "actions": len(after), "stop": stop, "error_phase": phase}  # fmt: skip

    rows = [row("ours", 1.2, [1.6, 1.4], "action limit"), row("ours", 1.0, [], "refused"),
            row("ours", 1.0, [1.8], "plan: unfolded"), row("ours", 0.2, [], "physics failure", "setup")]  # fmt: skip
    (t,) = coverage_table(rows, ["ours", "thesis"], ["3d", "colour"])
    assert t["trials"] == 3 and t["folded"] == pytest.approx((0.6 + 0.5 + 0.5) / 3)
    assert t["after_first"] == pytest.approx((0.8 + 0.9) / 2) and t["end"] == pytest.approx((0.7 + 0.5 + 0.9) / 3)
    assert t["actions"] == 1.0 and t["stops"]["plan: unfolded"] == 1 and t["stops"]["refused"] == 1 and t["stops"]["action limit"] == 1
    assert "| ours | 3d | 3 | 0.53 | 0.85 | 0.70 | 1.0 | 1 | 0 | 1 | 1 | 0 | 0 |" in coverage_md([t]).markdown()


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

    args = ["unfold.scene.engine=pybullet", "unfold.categories=[skirt]", "unfold.trials_7_3=1", "unfold.trials_7_4=0", "unfold.workers=2"]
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

    ours = {"columns": ["pants", "hoodie", "all"], "segmentation": [100.0, 50.0, 75.0]}
    t = render("t", ours, THESIS_TABLE_7_3["colour"])
    assert t.rows == [["segmentation", 100.0, 50.0, 75.0], ["segmentation, thesis (real robot)", 80, 20, 83.3]]


def test_the_crease_probe_splits_the_clustering_stage_by_the_highest_region_s_size(tmp_path):
    from evaluation.diagnostics.unfold_crease import main, sliver_stats

    def row(variant, method, share, on_fold, error=""):
        return {"spec": {"variant": variant, "method": method}, "error": error, "highest_on_fold": on_fold,
                "observations": [{"highest_region_share": share}]}  # fmt: skip

    rows = [row("3d", "thesis", 0.01, 0.0), row("3d", "thesis", 0.005, 1.0), row("3d", "thesis", 0.3, 0.9),
            row("3d", "ours", 0.01, 0.0), row("3d", "thesis", 0.01, 0.0, error="PhysicsFailure: x"),
            row("colour", "thesis", 0.2, 0.4)]  # fmt: skip
    s = sliver_stats(rows)
    assert s["3d"] == {"trials": 3, "share_median": 0.01, "sliver_share": 2 / 3, "clustering_sliver": 0.5, "clustering_rest": 1.0}
    assert s["colour"]["clustering_sliver"] is None and s["colour"]["clustering_rest"] == 0.0
    with pytest.raises(SystemExit, match="trials.jsonl is missing"):
        main([str(tmp_path)])
