"""Every file of conf/ composes against its schema: each stage config, each option of each config group (with a
stage config that uses the group) and each experiment; a schema-violating file fails. Group options hold only
what differs from their schema."""

from __future__ import annotations

import shutil

import pytest
from hydra.utils import instantiate
from omegaconf import OmegaConf

from conftest import CONF_DIR, compose_config
from pine.config import GROUP_SCHEMAS, STAGE_SCHEMAS, ConfigError, check

# the stage config each group's options are composed with, and the key that chooses the option there
GROUP_STAGE = {
    "ship": ("simulate", "ship"),
    "simulator": ("simulate", "simulator"),
    "maneuver": ("simulate", "maneuver"),
    "sensors": ("simulate", "sensors"),
    "tracking": ("simulate", "tracking"),
    "ekf": ("ekf", "ekf"),
    "physics": ("simulation", "physics"),
    "model": ("simulation", "model"),
    "loss": ("simulation", "loss"),
    "trainer": ("simulation", "trainer"),
    "search": ("search", "search"),
    "voyage": ("voyage", "voyage"),
    "data": ("voyage", "data"),
    "synthetic": ("simulate_voyage", "synthetic"),
    "identify": ("identify", "identify"),
}
DATA_STAGE = {
    "simulated": ("simulation", "finetune"),
    "runs": ("identify",),
    "auto": ("voyage",),  # any log, no ship config: pine voyage derives the ship from the log
}  # the other data options are voyage logs: voyage, finetune
DATA_REQUIRED = {"auto": ["data.path=any.nmea"]}  # the path is what the user gives
EXPERIMENT_STAGE = {"voyage_recommended": "voyage"}  # the others are for the simulation study
INSTANTIATED = {"ship", "maneuver", "sensors"}  # _target_ nodes: the schema's keys must fit the constructor


def _options(group: str) -> list[str]:
    return sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))


def _groups() -> list[str]:
    return sorted(p.name for p in CONF_DIR.iterdir() if p.is_dir() and p.name not in ("hydra", "experiment"))


CASES = [(g, o) for g in _groups() for o in _options(g)]


def test_every_group_has_a_schema_and_a_stage_to_compose_with():
    assert set(_groups()) == set(GROUP_STAGE), (
        "a new config group needs a schema (pine.config) and a GROUP_STAGE"
    )
    assert set(_groups()) <= set(GROUP_SCHEMAS)
    assert {p.stem for p in CONF_DIR.glob("*.yaml")} == set(STAGE_SCHEMAS)


@pytest.mark.parametrize("stage", sorted(STAGE_SCHEMAS))
def test_every_stage_config_composes(stage):
    cfg = compose_config(stage)
    assert OmegaConf.get_type(cfg) is STAGE_SCHEMAS[stage]


@pytest.mark.parametrize(("group", "option"), CASES, ids=[f"{g}={o}" for g, o in CASES])
def test_every_group_option_composes(group, option):
    stage, key = GROUP_STAGE[group]
    stages = DATA_STAGE.get(option, ("voyage", "finetune")) if group == "data" else (stage,)
    for name in stages:
        extra = DATA_REQUIRED.get(option, []) if group == "data" else []
        cfg = compose_config(name, [f"{key}={option}", *extra])
        node = cfg[key] if group != "maneuver" else cfg.maneuver
        assert OmegaConf.is_config(node) and not OmegaConf.is_missing(cfg, key)
        if group in INSTANTIATED:
            instantiate(node)
    if group == "maneuver":  # both maneuvers of the simulation study
        cfg = compose_config(
            "simulation", [f"maneuver@train_maneuver={option}", f"maneuver@test_maneuver={option}"]
        )
        instantiate(cfg.train_maneuver), instantiate(cfg.test_maneuver)


@pytest.mark.parametrize("experiment", _options("experiment"))
def test_every_experiment_composes_and_only_overrides(experiment):
    stage = EXPERIMENT_STAGE.get(experiment, "simulation")
    # the stage without an experiment (simulation's default experiment is sim_story)
    base = OmegaConf.to_container(
        compose_config(stage, ["~experiment"] if stage == "simulation" else []), resolve=False
    )
    cfg = OmegaConf.to_container(compose_config(stage, [f"experiment={experiment}"]), resolve=False)
    added = {
        k for k in _flat(cfg) if k not in _flat(base) and not k.startswith(("smooth.", "compare."))
    }  # smooth: null -> set; compare: {} -> its cases
    assert not added, f"experiment/{experiment}.yaml adds keys the stage does not have: {added}"


def test_linear_body_recipe_has_one_home_and_keeps_the_network_shape():
    sim = compose_config("simulation", ["experiment=sim_recommended"]).model
    voy = compose_config("voyage").model  # data=synthetic_voyage takes voyage_recommended
    for m in (sim, voy):
        assert (m.inputs, m.history, m.history_frame, m.activation) == ("nondim", 1, "body", "linear")
    assert (sim.hidden_layers, sim.width) == (5, 15) and (voy.hidden_layers, voy.width) == (3, 32)


def test_kass_takes_kvlcc2_coefficients_and_its_own_particulars():
    kass, kvlcc2 = (
        compose_config("simulate", ["ship=kass"]).ship,
        compose_config("simulate", ["ship=kvlcc2"]).ship,
    )
    assert kass.mmg == kvlcc2.mmg and kass.rudder_rate_deg_s == kvlcc2.rudder_rate_deg_s
    assert (kass.L, kass.m, kass.x_G, kass.displacement) == (163.55, 3.65e7, 0.0, None)


def test_voyage_ekf_noise_has_one_home():
    ekf = {
        d: compose_config("voyage", [f"data={d}"]).ekf
        for d in ("synthetic_voyage", "ferry_ais", "nbp1406_nmea")
    }
    assert all(
        list(e.Q.X) == [9.118e-09, 1.87e-07, 3.836e-05] and e.R.source == "config" for e in ekf.values()
    )
    assert compose_config("voyage", ["ekf=voyage"]).ekf.Q.X == compose_config("voyage").ekf.Q.X


def test_defaults_resolved_to_one_value():
    """The three defaults that disagreed between code, docstrings and YAML (issue 10)."""
    from pine.config import VoyageConfig
    from pine.voyage.frames import LogToStates

    voyage = compose_config("voyage", ["data=nbp1406_nmea"]).voyage
    assert voyage.min_train_samples == 200  # the data file's; the schema's is the YAML's 600
    assert VoyageConfig().min_train_samples == 600 and VoyageConfig().min_speed_kn == 2.0
    assert VoyageConfig().heading_rate.order == 2 and LogToStates({}).cfg.heading_rate.order == 2


def _flat(node, prefix=""):
    if isinstance(node, dict):
        out = {}
        for k, v in node.items():
            out.update(_flat(v, f"{prefix}{k}."))
        return out
    return {prefix[:-1]: node}


def _schema_of(group: str, raw) -> type | None:
    names = [d for d in (raw.get("defaults") or []) if isinstance(d, str) and d != "_self_"]
    if len(names) == 1 and names[0] in GROUP_SCHEMAS.get(group, {}):
        return GROUP_SCHEMAS[group][names[0]]
    return None


@pytest.mark.parametrize(("group", "option"), CASES, ids=[f"{g}={o}" for g, o in CASES])
def test_group_options_hold_only_what_differs_from_their_schema(group, option):
    raw = OmegaConf.load(CONF_DIR / group / f"{option}.yaml")
    schema = _schema_of(group, raw)
    if schema is None:  # a global data config, an option built on another option, or a mixin
        return
    base = OmegaConf.structured(schema)
    values = {k: v for k, v in _flat(OmegaConf.to_container(raw)).items() if k != "defaults"}
    repeated = [k for k, v in values.items() if OmegaConf.select(base, k, default="??") == v]
    assert not repeated, f"conf/{group}/{option}.yaml repeats its schema's defaults: {repeated}"


def test_a_schema_violating_file_fails_to_compose(tmp_path):
    conf = tmp_path / "conf"
    shutil.copytree(CONF_DIR, conf)
    path = conf / "trainer" / "default.yaml"
    path.write_text(path.read_text() + "epoch: 5\n")  # the typo of trainer.epochs
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    GlobalHydra.instance().clear()
    with pytest.raises(Exception, match="epoch"), initialize_config_dir(str(conf), version_base="1.3"):
        compose("simulation")
    GlobalHydra.instance().clear()
    path.write_text(path.read_text().replace("epoch: 5\n", "epochs: abc\n"))
    with pytest.raises(Exception, match="epochs"), initialize_config_dir(str(conf), version_base="1.3"):
        compose("simulation")
    GlobalHydra.instance().clear()


def test_check_refuses_keys_added_past_the_schema_and_missing_values():
    cfg = compose_config("simulation")
    OmegaConf.update(cfg, "trainer.epoch", 5, force_add=True)  # what Hydra's +trainer.epoch=5 does
    with pytest.raises(ConfigError, match=r"trainer\.epoch: unknown key; did you mean trainer\.epochs\?"):
        check(cfg)
    with pytest.raises(ConfigError, match=r"smooth\.sigma_s: required"):
        compose_config("simulation", ["experiment=paper_sim", "smooth={rts_weight: 0.5}"])


def test_library_functions_fill_partial_configs_from_the_schema():
    from pine.config import ModelConfig, typed

    m = typed(ModelConfig, {"width": 7})
    assert (m.width, m.hidden_layers, m.activation) == (7, 5, "tanh")
    with pytest.raises(Exception, match="widht"):
        typed(ModelConfig, {"widht": 7})
