import pytest
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf
from omegaconf.errors import ValidationError

from synth.config import ConfigError, HangingConfig, Preset, StripConfig, SynthConfig, check
from tests.conftest import CONFIGS, compose_synth, run_synth


@pytest.mark.parametrize("overrides", [[], ["preset=randomized"], ["dataset=hanging", "workers=2", "num_examples=24"]])
def test_every_synth_config_composes_and_checks(overrides):
    cfg = compose_synth(overrides)
    check(cfg)
    assert cfg.dataset.name == "hanging"
    assert cfg.dataset.cloth.vertices == 12 and cfg.dataset.cloth.side.mean == pytest.approx(0.479)
    assert list(cfg.dataset.grasp.mean) == [0.0, 0.0, 1.5] and list(cfg.dataset.grasp.std) == [0.01, 0.4, 0.2]
    assert cfg.dataset.camera.fx == pytest.approx(288.6) and (cfg.dataset.camera.width, cfg.dataset.camera.height) == (320, 240)
    assert cfg.dataset.t_floor == pytest.approx(0.81) and cfg.dataset.sim.num_samples == 51 and cfg.dataset.sim.fps == 24


def _leaves(d: dict, prefix: tuple = ()):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _leaves(v, (*prefix, k))
        else:
            yield (*prefix, k), v


def restated_defaults(yaml_path, schema) -> list[str]:
    """The keys of ``yaml_path`` (defaults list and ``hydra:`` aside) that are not in ``schema``
    or whose value equals the schema's default there."""
    raw = OmegaConf.to_container(OmegaConf.load(yaml_path))
    for key in ("defaults", "hydra"):
        raw.pop(key, None)
    defaults = OmegaConf.to_container(OmegaConf.structured(schema))
    bad = []
    for key, value in _leaves(raw):
        node = defaults
        for k in key[:-1]:
            node = node.get(k) if isinstance(node, dict) else None
        if not isinstance(node, dict) or key[-1] not in node or node[key[-1]] == value:
            bad.append(".".join(key))
    return bad


@pytest.mark.parametrize(
    "path, schema",
    [("synth.yaml", SynthConfig), ("dataset/hanging.yaml", HangingConfig), ("dataset/strip.yaml", StripConfig)],
)
def test_yaml_files_restate_no_schema_default(path, schema):
    """Defaults are written once, in `synth.config`: a value in a YAML file must be a key of
    its schema that differs from the schema's default."""
    assert restated_defaults(CONFIGS / path, schema) == []


def test_out_and_strip_backgrounds_dir_resolve():
    assert compose_synth().out == "data/hanging.h5"
    strip = compose_synth(["dataset=strip"])
    assert strip.out == "data/strip.h5" and strip.dataset.backgrounds_dir is None
    assert compose_synth(["dataset=strip", "backgrounds_dir=/some/dir"]).dataset.backgrounds_dir == "/some/dir"
    assert OmegaConf.to_container(strip.dataset, resolve=True) == OmegaConf.to_container(OmegaConf.structured(StripConfig))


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


@pytest.mark.parametrize(
    "overrides, key",
    [
        (["dataset.cloth.side=3"], "dataset.cloth.side"),
        (["dataset.hanger.friction=0.25"], "dataset.hanger.friction"),
        (["dataset=strip", "dataset.fold.height=0.1"], "dataset.fold.height"),
        (["dataset=strip", "dataset.table_texture.square=0.05"], "dataset.table_texture.square"),
        (["dataset=strip", "dataset.cloth.length=null"], "dataset.cloth.length"),
    ],
)
def test_a_scalar_for_a_bounded_normal_fails_at_composition(overrides, key):
    """A bounded normal is a `Dist` node: a scalar (or null) in its place is refused by the
    schema, naming the key, not by the scene in a worker."""
    with pytest.raises(ConfigCompositionException) as e:
        compose_synth(overrides)
    cause = e.value.__cause__
    assert isinstance(cause, ValidationError) and cause.full_key == key and key in str(cause)


def test_unknown_dist_key_fails_at_composition():
    for overrides, key in [(["dataset.cloth.sidee=0.4"], "dataset.cloth.sidee"), (["dataset=strip", "dataset.fold.height.meen=1"], "meen")]:
        with pytest.raises(ConfigCompositionException) as e:
            compose_synth(overrides)
        assert key in str(e.value.__cause__)


def test_cli_refuses_unknown_dataset_before_any_work(tmp_path):
    r = run_synth(["dataset=towel", f"out={tmp_path / 'x.h5'}"], check=False)
    assert r.returncode != 0 and "dataset" in r.stderr and "towel" in r.stderr
    r = run_synth(["dataset.cloth.side=3", "num_examples=2", f"out={tmp_path / 'x.h5'}"], check=False)
    assert r.returncode != 0 and "full_key: dataset.cloth.side" in r.stderr and "Dist" in r.stderr
    r = run_synth(["num_examples=-1", f"out={tmp_path / 'x.h5'}"], check=False)
    assert r.returncode != 0 and "num_examples" in r.stderr
    assert not any(tmp_path.iterdir())
