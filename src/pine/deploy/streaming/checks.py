"""The model against the stream: its ship, sample time and projection, and whether its inputs are causal."""

from __future__ import annotations

import logging
import statistics
from dataclasses import dataclass, field

import numpy as np

from pine.deploy.frame import FrameSpec
from pine.deploy.validate import InvalidInput
from pine.errors import ConfigError
from pine.voyage.frames import utm_crs

log = logging.getLogger("pine.estimate")


ON_MISMATCH = ("refuse", "warn", "off")


class StreamMismatch(InvalidInput):
    """The model was not made for this stream (ship, sample time or projection): ``check.on_mismatch=refuse``."""


@dataclass
class ModelCheck:
    """Compares the model's record (ship name, dt, frame) with the stream (``check.*`` of ``pine estimate``)."""

    model_name: str  # how the messages name the model (its URI)
    ship: str  # the model's ship (model.json)
    dt: float | None  # the model's sample time [s] (deploy.json)
    frame: FrameSpec | None = None
    uses_position: bool = False  # x or y among the model's inputs: the projection must be the training one
    on_mismatch: str = "refuse"
    stream_ship: str | None = None
    rate_tolerance: float = 2.0
    fixes: int = 3
    found: dict = field(default_factory=dict)  # reason -> message of each mismatch found
    interval_s: float | None = None  # the measured median fix interval
    _times: list = field(default_factory=list)

    def __post_init__(self):
        if self.on_mismatch not in ON_MISMATCH:
            raise ConfigError(f"check.on_mismatch={self.on_mismatch!r}: choose one of {list(ON_MISMATCH)}")
        if self.rate_tolerance <= 0 or int(self.fixes) < 1:
            raise ConfigError(
                f"check.rate_tolerance={self.rate_tolerance}, check.fixes={self.fixes}: need > 0 and >= 1"
            )
        self.fixes = int(self.fixes)

    def _describe(self) -> str:
        dt = f"dt {self.dt:g} s" if self.dt else "dt unknown"
        frame = f", frame {self.frame.origin}{' ' + self.frame.crs if self.frame and self.frame.crs else ''}"
        return f"model {self.model_name} (ship {self.ship or '?'}, {dt}{frame if self.frame else ''})"

    def _mismatch(self, reason: str, what: str) -> None:
        if self.on_mismatch == "off" or reason in self.found:
            return
        msg = f"{what}: use a model trained for this stream, or check.on_mismatch=warn to go on anyway"
        self.found[reason] = msg
        if self.on_mismatch == "refuse":
            raise StreamMismatch(self._describe(), msg, rule=f"{reason}_mismatch")
        log.warning("%s: %s", self._describe(), what)

    def start(self) -> None:
        """Before the first line: the ship, when the stream's is known."""
        if self.stream_ship and self.ship and self.stream_ship != self.ship:
            self._mismatch(
                "ship", f"it was trained for ship {self.ship!r}, the stream is from {self.stream_ship!r}"
            )

    def observe(self, fix) -> None:
        """Each accepted fix: the projection on the first, the fix interval once ``fixes`` intervals are in."""
        if self.on_mismatch == "off":
            return
        if not self._times and self.uses_position and self.frame is not None and self.frame.crs:
            zone = utm_crs(fix.lat, fix.lon)
            if zone != self.frame.crs:
                self._mismatch(
                    "frame",
                    f"its x, y inputs are metres in {self.frame.crs}, the stream's first fix "
                    f"({fix.lat:.4f}, {fix.lon:.4f}) lies in {zone}",
                )
        if self.interval_s is not None:
            return
        self._times.append(float(fix.time))
        if len(self._times) > self.fixes:
            self.interval_s = statistics.median(np.diff(self._times).tolist())
            self._times = self._times[:1]
            if self.dt and self.interval_s > self.rate_tolerance * self.dt:
                self._mismatch(
                    "rate",
                    f"the stream's fixes come every {self.interval_s:.3g} s (median of the first {self.fixes} "
                    f"intervals), more than check.rate_tolerance={self.rate_tolerance:g} x the model's "
                    f"{self.dt:g} s",
                )

    def metrics(self) -> dict:
        out = {f"check/{reason}_mismatch": 1 for reason in self.found}
        if self.interval_s is not None:
            out["check/fix_interval_s"] = self.interval_s
        return out


def require_causal(model) -> None:
    """A ConfigError for a model whose inputs a stream cannot give it (``info["input_states"]``,
    :func:`pine.model.fit.input_states`): one trained on zero-phase smoothed states, whose every input used the
    future and an RTS pass over the whole run, or on water-relative velocities, whose current came from an
    offline filter over the whole voyage; a stream of raw fixes would feed it other inputs than it was trained on."""
    states = (getattr(model, "info", None) or {}).get("input_states")
    if states == "smoothed":
        raise ConfigError(
            "the model was trained on zero-phase smoothed u, v, r (an offline estimator: its inputs use the "
            "future), which a stream cannot give it; for streaming train a causal or fixed-lag window model: "
            "experiment=sim_realtime (model.lag_s=<s>), or voyage_realtime on a voyage"
        )
    if states == "water-relative":
        raise ConfigError(
            "the model was trained on water-relative u, v (the voyage's current estimated from STW, offline), "
            "which a stream of fixes does not give it (no current filter runs in the stream); train it with "
            "voyage.current=off, or a window model (experiment=voyage_realtime), whose filter reads over ground"
        )
