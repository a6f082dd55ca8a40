"""Thin Hydra entry points, one per stage config (``pipelines/<config>.py``, run by ``pine <stage>``).

Each is the same line, ``main = entry("<config>")``: Hydra composes ``conf/<config>.yaml`` against its schema
(:mod:`pine.config`, registered on import) and :func:`pine.runtime.run_stage` runs the stage's library function.
"""

import hydra

from pine.config import stage_named  # importing pine.config registers the schemas before Hydra composes
from pine.paths import conf_dir
from pine.runtime import run_stage

# Absolute, so that Hydra finds conf/ whether a stage runs as `pine <stage>` or `python pipelines/<stage>.py`.
CONF_DIR = str(conf_dir())


def entry(config_name: str):
    """The Hydra main of the stage whose config is ``conf/<config_name>.yaml``."""
    stage = stage_named(config_name)

    @hydra.main(config_path=CONF_DIR, config_name=config_name, version_base="1.3")
    def main(cfg) -> dict:
        return run_stage(stage, cfg)

    return main
