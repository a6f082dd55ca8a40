# Run directories of every stage: outputs/<stage config>/<time>/ (the job is named after its config, whichever
# name the stage was called by). Each stage writes metrics.json and its data products here.
run:
  dir: outputs/${hydra.job.name}/${now:%Y-%m-%d_%H-%M-%S}
sweep:
  dir: multirun/${hydra.job.name}/${now:%Y-%m-%d_%H-%M-%S}
  subdir: ${hydra.job.num}
job:
  name: ${hydra.job.config_name}
  chdir: false
# The MLflow parent run of a multirun is created once, before the jobs, and its id handed to each job: jobs in
# parallel (hydra/launcher=joblib, ray, submitit_slurm) nest under one parent.
callbacks:
  mlflow_sweep_parent:
    _target_: pine.tracking.sweep.SweepParentCallback
