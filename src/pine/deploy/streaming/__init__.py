"""Real-time estimation: NMEA lines in, one (time, X, Y, N) per model time step out, as soon as possible.

Pipeline per line: :class:`~pine.voyage.nmea.NmeaAssembler` (fix when position, velocity and heading are
fresh) -> the fix's row rules (:func:`pine.deploy.validate.check_fix`) and the stream's time rules
(:class:`StreamClock`) -> :class:`~pine.deploy.frame.StreamFrame` (body-frame state) -> resampling onto the
model's time grid (linear interpolation between the last two states) -> the model's own ``features`` on the
short window it needs (its history) -> forces.

**Time rules** (:class:`StreamClock`, on the times of the fixes; every dropped fix is counted by reason):

- a fix at the time of the last accepted one is dropped (``time_repeat``); a fix before it is dropped
  (``time_back``): estimates never go back in time;
- a step longer than ``max_gap_s`` (a hole in the log, or a time stamp that jumps) restarts the state like a
  gap (``gaps``): the grid, the history window and the heading rate start again; no state is invented;
- right after such a jump, a fix back between the time before the jump and the jumped time shows that the
  jumped stamp was the corrupt one: the stream restarts on the old timeline (``time_outlier``);
- :data:`RESYNC_FIXES` fixes in a row behind the last accepted one that advance among themselves are a clock
  that was set back: the stream restarts on the new timeline (``time_resync``).

The line clock (:meth:`pine.voyage.nmea.NmeaAssembler.now` after each line) is watched too: a step back by
more than :data:`CLOCK_TOLERANCE_S` (``clock_back``) or forward by more than ``max_gap_s`` (``clock_jumps``)
is counted even where it dated no fix (e.g. one corrupted stamp on a ZDA line). Unreadable stamps are the
parser's ``bad_stamp``.

**Warm-up**: a model with a history window gets no estimate until the window holds history x stride + 1
grid states since the (re)start (``warmup``), so no rate is computed from a padded window. An estimate that
is not finite is dropped and counted (``nonfinite``). Counts add up: ``fixes`` = ``fixes_used`` +
``invalid_*`` + ``time_repeat`` + ``time_back``.

**The model against the stream** (:class:`ModelCheck`, ``check.*``): the model's ship against the stream's
(``check.ship``, when given), its sample time against the measured fix interval (median of the first
``check.fixes`` intervals; a stream slower than ``check.rate_tolerance`` x dt is a mismatch), and, for a
model with x, y inputs, its projection (UTM zone) against the first fix. ``check.on_mismatch``: ``refuse``
(:class:`StreamMismatch`, one line and exit 2 at the CLI), ``warn`` or ``off``.

**Latency**: from the moment a line is received (the source's ``received`` stamp: a UDP datagram's arrival,
a line read) to the moment the estimate it completes has been written and flushed (``on_estimate``
returned): p50 / p99 / max in :meth:`StreamStats.summary`, kept in a fixed-size histogram (constant memory
however long the stream runs).

State kept: the assembler's latest fields, the previous state, and the last ``history * stride + 1`` grid
states. The estimate for grid time t_k is written when the first fix at or after t_k arrives.

Modules, one job each: :mod:`~pine.deploy.streaming.estimator` (fixes -> estimates),
:mod:`~pine.deploy.streaming.clock` (the time rules), :mod:`~pine.deploy.streaming.checks` (the model against
the stream), :mod:`~pine.deploy.streaming.step` (one model step: window and forces) and
:mod:`~pine.deploy.streaming.telemetry` (counts and latencies).
"""

from pine.deploy.streaming.checks import ON_MISMATCH, ModelCheck, StreamMismatch, require_causal
from pine.deploy.streaming.clock import CLOCK_TOLERANCE_S, RESYNC_FIXES, StreamClock
from pine.deploy.streaming.estimator import StreamingEstimator
from pine.deploy.streaming.step import ForceStep, window_stream
from pine.deploy.streaming.telemetry import LatencyHistogram, StreamStats

__all__ = [
    "CLOCK_TOLERANCE_S",
    "ON_MISMATCH",
    "RESYNC_FIXES",
    "ForceStep",
    "LatencyHistogram",
    "ModelCheck",
    "StreamClock",
    "StreamMismatch",
    "StreamStats",
    "StreamingEstimator",
    "require_causal",
    "window_stream",
]
