"""The simulated ironing scene (synth/replay/iron.py) and its harness (evaluation/iron/)."""

from __future__ import annotations

import numpy as np
import pytest

from evaluation.iron import config as icfg
from evaluation.iron import metrics as imet
from evaluation.iron import report as irep
from evaluation.iron import trials as itr
from pipelines.iron import ControllerConfig
from synth.replay.iron import IroningSceneConfig, IroningWorld, Wrinkle, draw_trial


def test_trials_are_reproducible_and_wrinkles_are_tapered_ridges():
    a, b = draw_trial(np.random.default_rng(3), 2), draw_trial(np.random.default_rng(3), 2)
    assert a == b and len(a.wrinkles) == 2
    assert len(draw_trial(np.random.default_rng(3), 0).wrinkles) == 0
    with pytest.raises(ValueError, match="wrinkles must be 0, 1 or 2"):
        draw_trial(np.random.default_rng(0), 3)
    w = Wrinkle((0.0, 0.0), 0.0, 0.1, 0.02, 0.015)
    xy = np.array([[0.0, 0.0], [0.0, 0.015], [0.05, 0.0], [0.07, 0.0], [0.1, 0.0]])
    z = w.profile(xy, taper=0.04)
    assert z[0] == pytest.approx(0.02) and z[1] == pytest.approx(0.02 * np.exp(-0.5))
    assert z[2] == pytest.approx(0.02) and z[3] == pytest.approx(0.01) and z[4] == 0.0  # tapered beyond the crest


@pytest.fixture(scope="module")
def world():
    w = IroningWorld(draw_trial(np.random.default_rng(1), 1))
    w.settle(0.4)
    yield w
    w.close()


def test_the_wrinkle_stays_up_and_the_scan_labels_it(world):
    cfg = world.cfg
    assert 0.01 < world.wrinkle_height() < 0.03  # a ridge of 1.5-2.5 cm: it neither collapses nor explodes
    x = world.nodes()
    assert x[:, 2].min() > cfg.board_height  # on the board, not through it
    scan = world.scan(np.random.default_rng(0))
    assert scan.points.shape == scan.colors.shape and scan.points.dtype == np.float64
    assert 20_000 < scan.garment.sum() < 80_000  # a 0.4 x 0.3 m panel at 2.5 mm voxels
    assert np.all(scan.garment[scan.wrinkle])  # ground truth only on the garment
    assert np.all(scan.height[scan.wrinkle] > cfg.collision_margin + cfg.gt_height)
    assert 0.02 < scan.wrinkle.sum() / scan.garment.sum() < 0.5
    # the garment pixels' noise-free heights are the cloth's: a few mm above the board
    assert np.median(scan.height[scan.garment]) == pytest.approx(cfg.collision_margin, abs=0.002)


def test_the_wrist_sensor_reads_what_the_iron_presses_with(world):
    cfg = world.cfg
    # press on the board's bare nose (rigid contact): 10 N from the arm's spring
    target = np.array([0.35, 0.0, cfg.board_height])
    world.teleport(target + [0, 0, cfg.sole_half_extents[2] + 0.002] - world.park)
    world.command = target + [0, 0, cfg.sole_half_extents[2] - 10.0 / cfg.arm_stiffness_z] - world.park
    world.step(int(0.3 / cfg.dt))
    f = world.iron_force()
    assert f[2] == pytest.approx(-10.0, abs=1.0) and np.abs(f[:2]).max() < 1.0
    assert world.iron_position()[2] == pytest.approx(cfg.board_height, abs=0.003)
    world.teleport(world.PARK)
    world.step(int(0.1 / cfg.dt))
    assert np.abs(world.iron_force()).max() < 0.5  # in free air: the sole's weight is compensated


@pytest.fixture(scope="module")
def flex_world():
    import dataclasses

    from synth.replay.iron import make_world

    # the box sole on the board: the sensor is checked where the sole meets a solid
    cfg = dataclasses.replace(IroningSceneConfig(), engine="mujoco", flex_edge=0.04, flex_sole="box", flex_sole_stop=0.0)
    w = make_world(draw_trial(np.random.default_rng(1), 1, cfg), cfg)
    w.settle(0.3)
    yield w
    w.close()


def test_the_mujoco_garment_rests_on_the_board_and_its_scan_is_the_cloth_s_top(flex_world):
    w, cfg = flex_world, flex_world.cfg
    x = w.nodes()
    assert x[:, 2].min() > cfg.board_height and w.off_board_share() == 0.0
    assert 0.0 < w.wrinkle_height() < 0.03  # the ridge is there (it sags: 5 kPa bending), nothing exploded
    scan = w.scan(np.random.default_rng(0))
    assert 20_000 < scan.garment.sum() < 80_000
    assert np.all(scan.height[scan.wrinkle] > cfg.surface_height + cfg.gt_height)
    # the flat garment's rendered top: one layer's thickness (2 radii) above the board
    assert np.median(scan.height[scan.garment]) == pytest.approx(2 * cfg.flex_radius, abs=0.001)


def test_the_mujoco_scene_s_choices_are_checked():
    with pytest.raises(ValueError, match="engine must be one of"):
        IroningSceneConfig(engine="bullet")
    with pytest.raises(ValueError, match="flex_sole must be one of"):
        IroningSceneConfig(flex_sole="sphere")
    with pytest.raises(ValueError, match="flex_sole_stop must be in"):
        IroningSceneConfig(flex_sole_stop=0.007)  # above the cloth's thickness and a half: it would press nothing
    with pytest.raises(ValueError, match="flex_heat_set must be >= 0"):
        IroningSceneConfig(flex_heat_set=-1.0)
    with pytest.raises(ValueError, match="flex_impratio must be >= 1"):
        IroningSceneConfig(flex_impratio=0.5)
    # the replays' default is the bake-off's choice with the gliding sole; a PyBullet world refuses it
    cfg = IroningSceneConfig()
    assert (cfg.engine, cfg.flex_sole, cfg.flex_sole_stop) == ("mujoco", "rounded", 0.0045)
    with pytest.raises(ValueError, match="IroningWorld needs engine 'pybullet', got 'mujoco'"):
        IroningWorld(draw_trial(np.random.default_rng(0), 1), cfg)
    from synth.replay.unfold import SceneConfig, UnfoldWorld

    with pytest.raises(ValueError, match="UnfoldWorld needs engine 'pybullet', got 'mujoco'"):
        UnfoldWorld(None, SceneConfig())


def test_the_rounded_sole_stops_at_the_cloth_s_pressed_thickness_and_heat_sets_what_it_presses():
    from synth.replay.iron import make_world

    cfg = IroningSceneConfig(engine="mujoco", flex_edge=0.04, flex_sole="rounded",
                             flex_sole_stop=0.003, flex_heat_set=0.05)  # fmt: skip
    w = make_world(draw_trial(np.random.default_rng(1), 1, cfg), cfg)
    try:
        assert len(w.sole_geoms) == 5  # the flat core and four rims
        bare = np.array([0.35, 0.0, cfg.board_height])  # the nose, no cloth under it
        w.teleport(bare + [0, 0, cfg.sole_half_extents[2] + 0.002] - w.park)
        w.command = bare + [0, 0, cfg.sole_half_extents[2] - 10.0 / cfg.arm_stiffness_z] - w.park
        w.step(int(0.3 / cfg.flex_dt))
        # held by the stop, not the board: 10 N of the arm on it
        assert w.iron_position()[2] - cfg.board_height == pytest.approx(cfg.flex_sole_stop, abs=2e-4)
        assert not w.sole_on_board() and w.iron_force()[2] == pytest.approx(-10.0, abs=1.5)
        assert w.under_sole().size == 0
        # on the garment: what it presses is heat-set during a pass, nothing when parked
        centre = np.r_[w.nodes()[:, :2].mean(axis=0), cfg.board_height]
        w.teleport(centre + [0, 0, cfg.sole_half_extents[2] + 0.005] - w.park)
        w.command = centre + [0, 0, cfg.sole_half_extents[2] - 10.0 / cfg.arm_stiffness_z] - w.park
        w._begin_pass()
        w.step(int(0.3 / cfg.flex_dt))
        pressed = w.under_sole()
        assert pressed.size > 0 and w.heat_set_stencils > 0
        assert np.all(np.abs(w.nodes()[pressed, :2] - w.iron_position()[:2]) <= np.array(cfg.sole_half_extents[:2]) + 1e-9)
        w._end_pass()
        w.teleport(w.PARK)
        n = w.heat_set_stencils
        w.step(int(0.1 / cfg.flex_dt))
        assert w.heat_set_stencils == n and w.under_sole().size == 0
    finally:
        w.close()


def test_the_mujoco_iron_senses_what_it_presses_with(flex_world):
    """The force from the sole's momentum balance; MuJoCo's reported contact forces are not what
    moves the sole under the discrete integrator (on the cloth they read far more)."""
    w, cfg = flex_world, flex_world.cfg
    target = np.array([0.35, 0.0, cfg.board_height])  # the bare nose
    w.teleport(target + [0, 0, cfg.sole_half_extents[2] + 0.002] - w.park)
    w.command = target + [0, 0, cfg.sole_half_extents[2] - 10.0 / cfg.arm_stiffness_z] - w.park
    w.step(int(0.3 / cfg.flex_dt))
    w.iron_force()  # the reading averages the steps since the last one: the settling press is dropped
    w.step(int(0.1 / cfg.flex_dt))
    assert w.iron_force()[2] == pytest.approx(-10.0, abs=1.0) and w.sole_on_board()
    assert w.iron_position()[2] == pytest.approx(cfg.board_height, abs=0.003)
    w.teleport(w.PARK)
    w.step(int(0.05 / cfg.flex_dt))
    assert np.abs(w.iron_force()).max() < 1e-6 and not w.sole_on_board()  # in free air: the weight is compensated


def test_the_board_outline_is_convex_with_a_nose():
    cfg = IroningSceneConfig()
    w = IroningWorld.__new__(IroningWorld)
    w.cfg = cfg
    poly = w.board_outline()
    e = np.diff(np.vstack([poly, poly[:1]]), axis=0)
    cross = e[:, 0] * np.roll(e[:, 1], -1) - e[:, 1] * np.roll(e[:, 0], -1)
    assert np.all(cross >= -1e-12)  # counter-clockwise and convex (PyBullet takes the hull)
    assert poly[:, 0].max() == pytest.approx(cfg.board_length / 2) and poly[:, 1].max() == pytest.approx(cfg.board_width / 2)
    tip = poly[np.abs(poly[:, 0] - poly[:, 0].max()) < 0.05]
    assert np.abs(tip[:, 1]).max() < cfg.board_width / 2  # narrower at the nose


def test_off_board_share_counts_the_nodes_beyond_the_outline(world, monkeypatch):
    assert world.off_board_share() < 0.01  # laid on the board (a corner node may overhang its edge)
    x = world.nodes()
    shifted = x + [0.0, world.cfg.board_width, 0.0]  # every node beyond the +y edge
    monkeypatch.setattr(world, "nodes", lambda: np.vstack([x, shifted]))
    assert world.off_board_share() == pytest.approx(0.5)


def test_the_board_collides_deeper_than_it_renders_and_nodes_inside_it_fail(world, monkeypatch):
    from synth.world import PhysicsFailure

    cfg, pb = world.cfg, world.pb
    lo, hi = pb.getAABB(world.board, physicsClientId=world.cid)
    assert hi[2] == pytest.approx(cfg.board_height, abs=0.01)
    assert lo[2] == pytest.approx(cfg.board_height - cfg.board_collision_depth, abs=0.01)  # not the 3 cm slab
    x = world.nodes()
    world.check()  # resting on the board: fine
    sunk = x.copy()
    sunk[0, 2] = cfg.board_height - 0.02  # 2 cm into the board: the contact's penetration under the sole
    monkeypatch.setattr(world, "nodes", lambda: sunk)
    world.check()
    sunk[0, 2] = cfg.board_height - 0.05  # deeper than the board is thick
    with pytest.raises(PhysicsFailure, match="through_board: 1 garment nodes inside the board, the deepest 5.0 cm"):
        world.check()
    below = x + [0.0, world.cfg.board_width, -0.3]  # hanging beside the board, below its top: fine
    monkeypatch.setattr(world, "nodes", lambda: below)
    world.check()


def test_table_7_6_names_why_each_trial_stopped():
    it = {"iteration": 0, "wrinkleness": 0.2, "truth_share": 0.1, "wrinkle_height_m": 0.02, "perception_s": 4.0,
          "footprint_ratio": 0.8, "off_board_share": 0.25, "ironing_s": 90.0,
          "ironing": {"sim_s": 8.0, "force_mean_N": -19.5, "force_std_N": 2.0, "sole_on_board_share": 0.97,
                      "deepest_node_below_top_m": 0.0042}}  # fmt: skip
    rows = [{"spec": {"index": 0, "wrinkles": 1}, "iterations": [it], "stop": "garment displaced", "error": ""},
            {"spec": {"index": 1, "wrinkles": 2}, "iterations": [], "stop": "physics failure", "error": "PhysicsFailure: x"}]  # fmt: skip
    md = irep.table_7_6(rows, None, "thesis").markdown()
    assert "| 0 | 1 | stop | garment displaced |" in md and "| 1 | 2 | stop | PhysicsFailure: x |" in md
    assert "| -19.5 +- 2.0 | 97 | 4.2 | 80 | 25.0 |" in md  # force, sole on board %, node depth mm, footprint %, nodes off %


class _ScanWorld:
    """A fake ironing world: scans of the synthetic sheet of `test_iron_plan.scene`, whose
    garment keeps ``keep[k]`` of its length (cut at +x) at the k-th scan (None: a scan of 20
    points, which the perception refuses), and a
    simulator that reports ``off_board`` of the nodes beyond the board whatever the scans show."""

    def __init__(self, keep, off_board):
        self.keep, self.off_board, self.scans = list(keep), off_board, 0

    def scan(self, rng):
        from types import SimpleNamespace

        from test_iron_plan import scene

        pts, cols, truth, garment = scene()
        keep = self.keep[min(self.scans, len(self.keep) - 1)]
        self.scans += 1
        drop = garment & (pts[:, 0] > -0.3 + 0.6 * keep) if keep is not None else np.arange(len(pts)) >= 20
        return SimpleNamespace(points=pts[~drop], colors=cols[~drop], wrinkle=truth[~drop], garment=garment[~drop])

    def wrinkle_height(self):
        return 0.015

    def off_board_share(self):
        return self.off_board

    def iron_path(self, ctl):
        return {"completed": True}

    def settle(self, *a):
        pass

    def close(self):
        pass


@pytest.mark.parametrize(("keep", "off_board", "stop", "scans"),
                         [([1.0], 0.5, "iteration limit", 3),  # the simulator's state never decides
                          ([1.0, 0.6], 0.0, "garment displaced", 2),  # the scan's footprint shrank to 60%
                          ([1.0, None], 0.0, "perception failed: ", 2)])  # fmt: skip
def test_an_ironing_trial_stops_on_what_the_scan_shows_never_on_the_simulator_s_state(monkeypatch, keep, off_board, stop, scans):
    world = _ScanWorld(keep, off_board)
    monkeypatch.setattr(itr, "world_for", lambda spec, scene: (world, np.random.default_rng(0)))
    row = itr.ironing_trial(itr.IronSpec("ironing", 0, 1), IroningSceneConfig(), 2, ControllerConfig(), band=(0.0, 0.85))
    assert row["stop"].startswith(stop) and world.scans == scans and row["error"] == ""
    assert [i["off_board_share"] for i in row["iterations"]] == [off_board] * len(row["iterations"])  # measured, beside


def test_jsi_calibration_and_table_from_rows():
    assert itr.jsi(np.array([1, 1, 0, 0], bool), np.array([1, 0, 1, 0], bool)) == pytest.approx(1 / 3)
    assert itr.jsi(np.zeros(3, bool), np.zeros(3, bool)) == 1.0
    g = np.array([True] * 6 + [False] * 2)
    truth = np.array([1, 1, 1, 0, 0, 0, 0, 0], bool)
    vals = {"wild_exact": np.array([0.5, 0.6, 0.7, 1.0, 0.0, 0.99]), "rsd_min": np.array([0.01, 0.02, 0.03, 0.1, 0.1, 0.1])}
    s = itr.masks_jsi(g, truth, vals, (0.4, 0.95), 0.05)
    assert s["wild_exact"] == 1.0 and s["rsd_min"] == 1.0

    def row(kind, i, w, best):
        grid = {n: {icfg.grid_key(b): (0.9 if b == best else 0.1) for b in icfg.BAND_GRID} for n in icfg.WILD_NAMES}
        grid["rsd_min"] = {icfg.threshold_key(t): (0.8 if t == 0.03 else 0.2) for t in icfg.RSD_GRID}
        return {"spec": {"kind": kind, "index": i, "wrinkles": w, "seed": 0}, "error": "", "grid": grid,
                "jsi": {"wild_exact": 0.4, "wild_voxel": 0.5, "rsd_min": 0.3, "wild_exact_pct": 0.45}, "garment_points": 100,
                "points": 1000,
                "segmentation_iou": 0.97, "seconds": {"wild_exact": 2.0, "wild_voxel": 0.1, "rsd_min": 3.0, "plan_ironing": 1.0}}
    # fmt: skip

    cal = imet.calibrate([row("calibration", i, 1, (0.2, 0.8)) for i in range(3)])
    assert cal["wild_band"] == [0.2, 0.8] and cal["rsd_threshold"] == 0.03 and cal["trials"] == 3
    assert cal["wild_pct_band"] == [0.2, 0.8]
    tab = imet.table_7_5([row("perception", 0, 1, (0.2, 0.8)), row("perception", 1, 2, (0.0, 0.5))], cal)
    assert tab["thesis band, RSD ours"]["wild_exact"]["all"] == 40.0
    assert tab["calibrated thresholds"]["wild_exact"] == {"all": 50.0, "one wrinkle": 90.0, "two wrinkles": 10.0}
    assert tab["calibrated thresholds"]["rsd_min"]["all"] == 80.0 and tab["trials"] == 2
    assert tab["thesis band, RSD ours"]["wild_exact_pct"]["all"] == 45.0 and tab["calibrated thresholds"]["wild_exact_pct"]["all"] == 50.0
    assert "| thesis band, RSD ours | all | 40.0 | 50.0 | 30.0 | 45.0 |" in irep.table_7_5(tab, cal).markdown()
    with pytest.raises(ValueError, match="no calibration trial"):
        imet.calibrate([{**row("calibration", 0, 1, (0.2, 0.8)), "error": "PhysicsFailure: x"}])
    kinds = [s.kind for s in itr.specs(4, 2, 3, 0)]
    assert kinds == ["perception"] * 4 + ["calibration"] * 2 + ["ironing"] * 3 + ["flat"]
    assert [s.wrinkles for s in itr.specs(4, 0, 0, 0)[:4]] == [1, 1, 2, 2]


def _evaluate(tmp_path, *overrides):
    from conftest import compose_evaluate

    return itr.run(compose_evaluate("iron", tmp_path, *overrides))


def test_harness_rejects_bad_settings_before_running(tmp_path):
    for bad, match in (("iron.perception_trials=-1", "perception_trials"), ("iron.ironing_bands=[magic]", "ironing_bands"),
                       ("iron.calibration_trials=0", "calibration_trials"), ("+iron.scene.wobble=1", "wobble")):  # fmt: skip
        with pytest.raises((ValueError, TypeError), match=match):
            _evaluate(tmp_path, bad)
    assert not (tmp_path / "trials.jsonl").exists()


@pytest.mark.slow
def test_harness_runs_perception_and_ironing_trials_and_resumes(tmp_path):
    import json

    args = ["iron.scene.engine=pybullet", "iron.perception_trials=1", "iron.calibration_trials=1", "iron.ironing_trials=1",
            "iron.max_iterations=1", "iron.ironing_bands=[calibrated]"]  # fmt: skip
    _evaluate(tmp_path, *args)
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert (tmp_path / "index.html").exists() and (tmp_path / "figure_7_10_calibrated.png").exists()
    assert m["table_7_5"]["trials"] == 1 and len(m["table_7_6"]["calibrated"][0]["iterations"]) == 2
    it = m["table_7_6"]["calibrated"][0]["iterations"][0]
    assert it["ironing"]["completed"] and it["ironing"]["force_mean_N"] == pytest.approx(-20, abs=5)
    assert it["footprint_ratio"] == 1.0 and it["off_board_share"] < 0.1
    assert it["ironing"]["deepest_node_below_top_m"] < IroningSceneConfig().board_tunnel_tolerance
    stop, last = m["table_7_6"]["calibrated"][0]["stop"], m["table_7_6"]["calibrated"][0]["iterations"][-1]
    assert stop in {"iteration limit", "no path", "zero wrinkleness", "garment displaced"}  # not a physics failure
    assert (stop == "garment displaced") == (last["footprint_ratio"] < icfg.FOOTPRINT_LIMIT)
    lines = (tmp_path / "trials.jsonl").read_text().splitlines()
    _evaluate(tmp_path, *args)  # everything done: nothing re-run
    assert (tmp_path / "trials.jsonl").read_text().splitlines() == lines
    _evaluate(tmp_path, *args[:3], "iron.ironing_trials=2", *args[4:], "iron.run_missing=false")  # reports, runs nothing
    assert (tmp_path / "trials.jsonl").read_text().splitlines() == lines
    assert json.loads((tmp_path / "metrics.json").read_text())["table_7_6"]["calibrated"][0]["stop"] == stop


def test_the_drag_probe_parses_scene_overrides_as_their_field_s_type():
    from evaluation.diagnostics.iron_drag import scene_overrides

    cfg = scene_overrides(["engine=mujoco", "flex_sole_stop=0.003", "flex_iterations=20", "sole_half_extents=[0.07,0.04,0.01]"],
                          IroningSceneConfig)  # fmt: skip
    assert (cfg.engine, cfg.flex_sole_stop, cfg.flex_iterations) == ("mujoco", 0.003, 20)
    assert cfg.sole_half_extents == (0.07, 0.04, 0.01)
    with pytest.raises(SystemExit, match="flex_stop"):
        scene_overrides(["flex_stop=0.003"], IroningSceneConfig)
    with pytest.raises(SystemExit, match="could not be converted"):
        scene_overrides(["flex_iterations=many"], IroningSceneConfig)
    with pytest.raises(ValueError, match="flex_sole must be one of"):
        scene_overrides(["flex_sole=disc"], IroningSceneConfig)


def test_the_raw_plan_band_plans_on_the_descriptor_s_own_values_and_zero_wrinkleness_is_the_stop(monkeypatch):
    seen = []
    monkeypatch.setattr(itr, "ironing_trial", lambda spec, scene, n, ctl, band, normalise: seen.append((band, normalise)) or {})
    bands = {"thesis": (0.4, 0.95), "raw": (0.4, 0.95), "calibrated": (0.0, 0.8)}
    for b in ("thesis", "raw", "calibrated"):
        itr.run_one((itr.IronSpec("ironing", 0, 1, 0, b), None, 1, None, bands))
    assert seen == [((0.4, 0.95), "minmax"), ((0.4, 0.95), "none"), ((0.0, 0.8), "minmax")]
    row = {"footprint_ratio": 1.0}
    assert itr._stop_reason(row, 0, 0.0) == "zero wrinkleness"  # nothing flagged: no path either, the thesis's stop
    assert itr._stop_reason(row, 0, 0.1) == "no path" and itr._stop_reason(row, 3, 0.1) == "iteration limit"
