"""``pine <stage> [hydra overrides]``: one console script for every stage in ``pipelines/``.

``pine simulate-maneuver maneuver=zigzag_20_20`` is the same as ``python pipelines/simulate.py
maneuver=zigzag_20_20``; every Hydra flag works (``--help``, ``--cfg job``, ``-m``, ``hydra.run.dir=DIR``).
Before the stage starts, the config is composed once with the overrides (every combination of a ``-m`` sweep)
and checked against its schema, so a misspelt key, a value of the wrong type or an unknown option is one line
on stderr and exit code 2 within seconds, before any work.
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

import pine.config as config
from pine.config.stages import STAGES, Stage, stage_named
from pine.paths import conf_dir

# `pine ekf data=run.parquet`: `data` is also a config group (conf/data/), so a file path given to it is
# passed on as the plain key `data.path`; group choices (no path separator, no dataset suffix) are left alone.
PATH_SHORTHAND = {"ekf": "data.path", "ekf-tune": "data.path"}
_DATASET_SUFFIXES = (".parquet", ".csv")
# Hydra flags that print something and run nothing: no config to check
_NO_CHECK = ("help", "hydra_help", "version", "shell_completion", "info", "experimental_rerun")
_MAX_SWEEP_CHECKS = 64


# `pine voyage data.path=FILE` (or `data=FILE`) with no data config: the log is read by data=auto (format, sample
# time, ship detected from the file); a data option named as well (`data=ferry_ais data.path=...`) is kept.
# Without ship=, `ship.L=40` (B, d, C_b) gives what is known of that ship: voyage.ship_given.
AUTO_DATA = {"voyage": "auto"}


def _is_path(value: str) -> bool:
    return "/" in value or value.lower().endswith(
        (*_DATASET_SUFFIXES, ".nmea", ".txt", ".log", ".raw", ".n2k")
    )


def _expand_path_shorthand(stage: str, args: list[str]) -> list[str]:
    key = PATH_SHORTHAND.get(stage)
    auto = AUTO_DATA.get(stage)
    if key is None and auto is None:
        return args
    out = []
    for arg in args:
        if arg.startswith("data=") and _is_path(arg[len("data=") :]):
            arg = f"{key or 'data.path'}={arg[len('data=') :]}"
        out.append(arg)
    if (
        auto is not None
        and any(a.startswith("data.path=") for a in out)
        and not any(a.startswith("data=") for a in out)
    ):
        out.insert(0, f"data={auto}")
    if f"data={auto}" in out and not any(a.startswith("ship=") for a in out):
        # no ship config: `ship.L=40` is what is known of the ship derived from the log (voyage.ship_given)
        out = [f"+voyage.ship_given.{a[len('ship.') :]}" if a.startswith("ship.") else a for a in out]
    return out


def usage() -> str:
    lines = ["usage: pine <stage> [hydra overrides]   (pine <stage> --help for its config)", "", "stages:"]
    lines += [f"  {s.name:<18} {s.help}" for s in STAGES]
    old = [f"{alias} = {s.name}" for s in STAGES for alias in s.aliases]
    if old:
        lines += ["", "old names, kept as aliases for one release: " + ", ".join(old)]
    return "\n".join(lines)


def _sweeps(overrides: list[str]) -> list[list[str]]:
    """The override lists of every job of a ``-m`` sweep (the cartesian product of the sweep values)."""
    import itertools

    from hydra.core.override_parser.overrides_parser import OverridesParser

    choices = []
    for o in OverridesParser.create().parse_overrides(overrides=overrides):
        if o.is_sweep_override():
            key = o.get_key_element()
            choices.append([f"{key}={v}" for v in o.sweep_string_iterator()])
        else:
            choices.append([o.input_line])
    return [list(job) for job in itertools.product(*choices)]


def check_config(stage: Stage, args: list[str]) -> str | None:
    """Compose the stage's config with ``args`` (as Hydra will) and check it against its schema: None when it
    is sound, else one line naming the key or option."""
    from hydra import compose, initialize_config_dir
    from hydra._internal.utils import get_args_parser  # Hydra's own command line, as hydra.main parses it
    from hydra.core.global_hydra import GlobalHydra

    try:
        parsed = get_args_parser().parse_args(args)
    except SystemExit:  # argparse said why
        return None
    if any(getattr(parsed, flag, None) for flag in _NO_CHECK):
        return None
    overrides = list(parsed.overrides)
    if parsed.config_dir:
        overrides.append(f"hydra.searchpath=[file://{Path(parsed.config_dir).resolve()}]")
    try:
        jobs = _sweeps(overrides) if parsed.multirun else [overrides]
        GlobalHydra.instance().clear()
        with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
            for job in jobs[:_MAX_SWEEP_CHECKS]:
                config.check(compose(config_name=parsed.config_name or stage.config, overrides=job))
    except Exception as exc:
        return config.one_line(exc)
    finally:
        GlobalHydra.instance().clear()
    return None


def _stage_for(name: str) -> Stage | None:
    """The stage a CLI name or alias names (a config name that is not also a stage name is no stage name)."""
    stage = stage_named(name)
    if stage is None or (name == stage.config and name not in (stage.name, *stage.aliases)):
        return None
    return stage


def refusal(argv: list[str]) -> str | None:
    """The one line ``pine <argv>`` stops with (exit code 2) before any stage work: an unknown stage, or a config
    that does not compose or breaks its schema; None when the command would run. Nothing is run."""
    stage = _stage_for(argv[0])
    if stage is None:
        return f"pine: unknown stage {argv[0]!r}"
    problem = check_config(stage, _expand_path_shorthand(stage.name, argv[1:]))
    return f"pine {argv[0]}: {problem}" if problem else None


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv:
        print(usage(), file=sys.stderr)
        return 2
    if argv[0] in ("-h", "--help", "help"):
        print(usage())
        return 0
    name, stage = argv[0], _stage_for(argv[0])
    if stage is None:
        print(f"pine: unknown stage {name!r}\n\n{usage()}", file=sys.stderr)
        return 2
    problem = refusal(argv)
    if problem:
        print(problem, file=sys.stderr)
        return 2
    rest = _expand_path_shorthand(stage.name, argv[1:])
    if name in stage.aliases:
        print(
            f"pine: {name!r} is now 'pine {stage.name}' (the old name works for one more release)",
            file=sys.stderr,
        )
    module = importlib.import_module(f"pipelines.{stage.config}")
    sys.argv = [f"pine {stage.name}", *rest]
    module.main()
    return 0


if __name__ == "__main__":
    sys.exit(main())
