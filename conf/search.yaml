# pine search: Optuna architecture search over the config of another stage (pine simulation by default).
#   pine search                                   # search=paper_grid, SQLite study in mlruns/optuna.db
#   pine search search=tpe                        # TPE + pruner over the same space + lr + lambda_d/lambda_p
#   pine search search.storage=postgresql://user@host/db   # several workers (any machine) share one study
# Running the same command again resumes the study (same storage + study name).
defaults:
  - search: paper_grid
  - tracking: mlflow
  - hydra: default
  - _self_

search:
  storage: null               # null = sqlite:///<project>/mlruns/optuna.db; or postgresql://user:pw@host:5432/db
  study_name: null            # null = search.name; same name + storage = same study (resume / share)
  seed: 0                     # sampler seed (every trial trains with the base config's own seed)
  seed_per_worker: true       # TPE/random: salt the seed with the process id, so parallel workers draw different trials
  heartbeat_interval: 10      # s; a worker that stops beating for grace_period s is dead: its trial is re-run
  grace_period: 30            # s
  max_retry: 3                # re-runs of a cell whose worker died
  max_trials_per_worker: null # stop this process after N trials (null = until the study is done)
  n_startup_trials: 10        # TPE: random trials before the model
  plots: true                 # Optuna contour / importance / history figures (PNG in the run dir + MLflow)

tracking:
  experiment: pine-search
