# pine export: register a trained PINE model in the MLflow model registry (pyfunc) and write model.onnx
defaults:
  - tracking: mlflow
  - hydra: default
  - _self_

source:
  path: null             # a saved model dir (model.json + weights.pt), e.g. outputs/simulation/<date>/models/pine_lp_ld
  run_id: null           # an MLflow run holding the model (a stage run or its nested training run)
  stage: simulation      # else: the latest FINISHED run of this stage (simulation | voyage | finetune)
  experiment: null       # restrict the search to this experiment (null: all)
  model_key: pine_lp_ld  # which model of a stage run: pine_lp_ld (PINE(L_p+L_d)) or pine_lp
name: null               # registered model name; null = pine-<ship> (simulation runs, paths), pine-<ship>-<stage> otherwise (pine-kass-voyage)
alias: champion          # alias set on the new version (null: none)
dt: null                 # model sample time [s] for the stream; null = the training run's (voyage.dt / simulator.dt)
frame:                   # raw voyage fields -> states (pine.deploy.frame)
  origin: auto           # auto | absolute (UTM-trained models) | first (x, y relative to the first fix: simulation-trained)
  crs: null              # projection of the training log; null = the training run's voyage crs, else the first fix's UTM zone
  psi0_deg: null         # heading branch reference [deg]; null = the training mean of psi
  heading: null          # true_north | grid; null = the training run's voyage.heading (true_north for simulations)
  rot: null              # field | heading; null = the training run's r source (pine.r_source tag), else field
  rate_window: null      # stream heading rate (rot=heading or no ROT): polynomial fit of order rate_order over the last N fixes;
  rate_order: null       # null = the run's voyage.heading_rate (savgol window/order), else 2/1 (backward difference)
  rate_at: null          # newest (slope at the newest fix, no delay) | center (as the voyage stage's savgol: estimates
                         # (window-1)/2 fixes late); null = center for a savgol-trained voyage model, else newest
onnx:
  enabled: true
  opset: 17
  rtol: 1.0e-6           # export fails if onnxruntime differs from torch by more (relative to each force's scale)
verify: true             # load models:/<name>@<alias> back with mlflow.pyfunc and compare
