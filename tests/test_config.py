import pytest
from omegaconf import OmegaConf

from synth.config import ConfigError, HangingConfig, Preset, check
from tests.conftest import compose_synth, run_synth


@pytest.mark.parametrize("overrides", [[], ["preset=randomized"], ["dataset=hanging", "workers=2", "num_examples=24"]])
def test_every_synth_config_composes_and_checks(overrides):
    cfg = compose_synth(overrides)
    check(cfg)
    assert cfg.dataset.name == "hanging"
    assert cfg.dataset.cloth.vertices == 12 and cfg.dataset.cloth.side.mean == pytest.approx(0.479)
    assert list(cfg.dataset.grasp.mean) == [0.0, 0.0, 1.5] and list(cfg.dataset.grasp.std) == [0.01, 0.4, 0.2]
    assert cfg.dataset.camera.fx == pytest.approx(288.6) and (cfg.dataset.camera.width, cfg.dataset.camera.height) == (320, 240)
    assert cfg.dataset.t_floor == pytest.approx(0.81) and cfg.dataset.sim.num_samples == 51 and cfg.dataset.sim.fps == 24


def test_yaml_and_schema_defaults_agree():
    assert compose_synth().dataset == OmegaConf.structured(HangingConfig)


@pytest.mark.parametrize(
    "override, key",
    [
        ("num_examples=-3", "num_examples"),
        ("workers=0", "workers"),
        ("dataset.cloth.mass.std=-0.1", "dataset.cloth.mass.std"),
        ("dataset.grasp.std=[0.01,-0.4,0.2]", "dataset.grasp.std"),
        ("dataset.cloth.side.low=0.7", "dataset.cloth.side"),
        ("dataset.sim.dt=0.01", "dataset.sim.fps * dataset.sim.dt"),
        ("out=foo.txt", "out"),
        ("job=3", "job"),
        ("overwrite=true job=0 num_jobs=2", "overwrite"),
    ],
)
def test_bad_values_fail_naming_the_key(override, key):
    cfg = compose_synth(override.split())
    with pytest.raises(ConfigError, match=key.replace("*", r"\*").replace(".", r"\.")):
        check(cfg)


def test_unknown_key_and_wrong_type_fail_at_composition():
    with pytest.raises(Exception, match="no_such_key"):
        compose_synth(["dataset.cloth.no_such_key=1"])
    with pytest.raises(Exception, match="num_examples"):
        compose_synth(["num_examples=many"])
    with pytest.raises(Exception, match="preset"):
        compose_synth(["preset=wild"])
    assert compose_synth(["preset=thesis"]).preset == Preset.thesis


def test_cli_refuses_unknown_dataset_before_any_work(tmp_path):
    r = run_synth(["dataset=towel", f"out={tmp_path / 'x.h5'}"], check=False)
    assert r.returncode != 0 and "dataset" in r.stderr and "towel" in r.stderr
    r = run_synth(["num_examples=-1", f"out={tmp_path / 'x.h5'}"], check=False)
    assert r.returncode != 0 and "num_examples" in r.stderr
    assert not any(tmp_path.iterdir())
