# pine estimate: real-time force estimates from an NMEA 0183 stream, one line per estimate (time, X, Y, N)
defaults:
  - tracking: mlflow
  - hydra: default
  - _self_

model_uri: models:/pine-kass@champion  # a registered model URI (pine export), or a saved model / export run directory
source:
  kind: stdin            # stdin | file | udp
  path: null             # kind=file: the NMEA file (an optional logger time stamp before each sentence is fine)
  pace: fast             # kind=file: fast (as fast as possible) | realtime (the stream's own time stamps)
  speed: 1.0             # pace=realtime: playback speed factor
  host: 127.0.0.1        # kind=udp: address to bind (onboard NMEA over UDP, IEC 61162-450 style)
  port: 10110            # kind=udp: the usual NMEA-over-UDP port
  idle_timeout: null     # kind=udp: stop after this many seconds without a datagram [s]; null = run until Ctrl-C
output:
  path: "-"              # "-" = stdout; else a file (relative paths go into the run dir)
  format: csv            # csv | jsonl
  time_format: iso       # iso (UTC, ms) | posix [s]
resample: true           # one estimate per model time step (linear interpolation between fixes); false = one per fix
dt: null                 # grid step [s]; null = the model's (exported with it)
max_gap_s: null          # a longer gap between fixes restarts the grid and the history; null = 10 dt
backend: onnx            # onnx (the exported graph, onnxruntime) | torch (PineModel.export_module)
frame:                   # overrides of the exported frame spec (null = as exported)
  origin: null           # absolute | first
  crs: null
  psi0_deg: null
  heading: null
  rot: null
  rate_window: null
  rate_order: null
  rate_at: null
nmea:
  require_checksum: true # a sentence without *hh counts as bad
  max_sog_kn: 60.0       # sentinel limits: larger values count as bad
  max_rot_deg_min: 720.0
  time_source: auto      # auto: the logger time stamp before each sentence when present (as pine voyage reads NMEA), else the
                         # sentences' UTC | sentence: always the NMEA UTC (RMC/ZDA date, RMC/GGA time) | logger: always the prefix
log_run: true            # record the stream's counts and latency as an MLflow run (pine-estimate)
