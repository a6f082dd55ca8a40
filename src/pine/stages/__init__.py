"""Stage logic (library side of ``pipelines/<stage>.py``): each stage module exposes ``run(cfg, out)``."""
