"""The machine's cores are used by default: a pack trains on the cores this process may use, shared among the
worker processes beside it; one plain knob (trainer.pack_threads) overrides it."""

from __future__ import annotations

import os

import pytest

from pine import machine
from pine.errors import ConfigError


def test_pack_threads_default_to_the_cores_shared_among_the_workers(monkeypatch):
    cores = len(os.sched_getaffinity(0))
    monkeypatch.delenv("PINE_WORKERS", raising=False)
    assert machine.cores() == cores
    assert machine.pack_threads("auto") == cores
    monkeypatch.setenv("PINE_WORKERS", str(cores))
    assert machine.pack_threads("auto") == 1
    monkeypatch.setenv("PINE_WORKERS", str(4 * cores))
    assert machine.pack_threads("auto") == 1  # never below one thread


def test_an_explicit_pack_threads_wins_and_a_bad_one_names_the_key():
    assert machine.pack_threads(3) == 3 and machine.pack_threads("2") == 2
    with pytest.raises(ConfigError, match="trainer.pack_threads"):
        machine.pack_threads(0)


def test_the_trainer_config_defaults_to_auto(compose):
    cfg = compose("simulation", [])
    assert cfg.trainer.pack_threads == "auto"
    assert compose("simulation", ["trainer.pack_threads=1"]).trainer.pack_threads == 1


def test_a_search_hands_its_pack_threads_to_every_trial(compose, tmp_path):
    """search.pack_threads (auto by default) is every trial's trainer.pack_threads, whatever the base config says."""
    from conftest import CONF_DIR
    from pine.search.objective import Objective
    from pine.search.space import parse_space

    cfg = compose("search", ["search.pack_threads=1"])
    obj = Objective(cfg, parse_space(cfg.search.space), [10], None, None, "", conf_dir=CONF_DIR)
    values = {p.name: p.choices[0] for p in obj.params}
    assert obj.trial_config(values).trainer.pack_threads == 1
    auto = compose("search", [])
    obj = Objective(auto, parse_space(auto.search.space), [10], None, None, "", conf_dir=CONF_DIR)
    assert obj.trial_config(values).trainer.pack_threads == "auto"
