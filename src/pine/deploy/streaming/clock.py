"""The stream's time rules on fix times: repeats and steps back dropped, jumps restarted, a reset clock."""

from __future__ import annotations

RESYNC_FIXES = 3  # fixes in a row behind the last accepted one (advancing) that reset the stream's clock
CLOCK_TOLERANCE_S = 1.0  # a line clock step back by more than this is counted (multiplexers reorder a little)


class StreamClock:
    """The stream's time rules on fix times (:mod:`pine.deploy.streaming`). :meth:`admit` (t [s]) ->
    ``accept``, ``restart`` (accept after restarting the state; :attr:`reason` says why: gap, time_outlier,
    time_resync) or ``drop`` (:attr:`reason`: time_repeat, time_back)."""

    def __init__(self, max_gap_s: float | None):
        self.max_gap_s = max_gap_s
        self.last: float | None = None  # time of the last accepted fix
        self._before_jump: float | None = (
            None  # the time before a jump, while only the jumped fix followed it
        )
        self._behind: list[float] = []  # the current run of fixes behind the last accepted one
        self.reason = ""

    def admit(self, t: float) -> str:
        last = self.last
        if last is None:
            return self._take(t, "accept", "")
        if t == last:
            self.reason = "time_repeat"
            return "drop"
        if t < last:
            if self._before_jump is not None and t > self._before_jump:
                return self._take(t, "restart", "time_outlier")
            run = self._behind
            if run and not (run[-1] < t and (self.max_gap_s is None or t - run[-1] <= self.max_gap_s)):
                run.clear()
            run.append(t)
            if len(run) >= RESYNC_FIXES:
                return self._take(t, "restart", "time_resync")
            self.reason = "time_back"
            return "drop"
        if self.max_gap_s is not None and t - last > self.max_gap_s:
            action = self._take(t, "restart", "gap")
            self._before_jump = last
            return action
        return self._take(t, "accept", "")

    def _take(self, t: float, action: str, reason: str) -> str:
        self.last, self.reason = t, reason
        self._before_jump = None
        self._behind.clear()
        return action
