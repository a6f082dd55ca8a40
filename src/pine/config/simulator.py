"""Schemas of the ``simulator``, ``maneuver`` and ``sensors`` groups (:mod:`pine.simulator`)."""

from __future__ import annotations

from dataclasses import dataclass

from omegaconf import MISSING


@dataclass
class SimulatorConfig:
    """Time-domain MMG simulation (:func:`pine.simulator.simulate_dataset`)."""

    dt: float = 0.1  # [s] output grid (paper: 0.1 s)
    rtol: float = 1.0e-9  # DOP853 tolerances; switches are located by solver events, not rounded to dt
    atol: float = 1.0e-9
    U0_kn: float | None = None  # [kn] approach speed; None = the ship's U0_kn
    n_rps: float | None = None  # [rps] propeller revolutions; None = the self-propulsion point at U0
    psi0_deg: float = 0.0  # [deg] initial heading
    # None: the ship's MMG equations; a directory: the neural hydrodynamic model saved there
    # (pine.simulator.neural; `pine identify identify.neural.enabled=true` writes <run dir>/neural_model)
    hydrodynamics: str | None = None


# One schema per maneuver kind: their keys differ, and each refuses the others' keys.
@dataclass
class ZigzagConfig:
    """IMO zigzag (:class:`pine.simulator.Zigzag`): rudder +-delta_deg, reversed at +-psi_deg heading change."""

    _target_: str = "pine.simulator.Zigzag"
    delta_deg: float = MISSING
    psi_deg: float = MISSING
    duration: float = 1200.0  # [s]: >= 5 reversals for both shipped ships
    first: str = "starboard"  # starboard | port
    name: str | None = None  # None = zigzag_<delta>_<psi>


@dataclass
class TurningCircleConfig:
    """Turning circle (:class:`pine.simulator.TurningCircle`): rudder delta_deg to starboard (negative: port)."""

    _target_: str = "pine.simulator.TurningCircle"
    delta_deg: float = MISSING
    duration: float = 1200.0  # [s]
    name: str | None = None  # None = turning_<delta>


@dataclass
class ScriptedRudderConfig:
    """Scripted rudder (:class:`pine.simulator.ScriptedRudder`): command angles_deg[i] from times[i] [s]."""

    _target_: str = "pine.simulator.ScriptedRudder"
    times: list[float] = MISSING
    angles_deg: list[float] = MISSING
    duration: float = 600.0  # [s]
    name: str = "scripted"


@dataclass
class SensorsConfig:
    """White sensor noise, 1 sigma, on the measured states (:class:`pine.simulator.SensorModel`)."""

    _target_: str = "pine.simulator.SensorModel"
    name: str = MISSING
    position_m: float = 0.0  # GNSS position, per axis
    speed_m_s: float = 0.0  # u, v
    heading_deg: float = 0.0  # gyro
    rot_deg_s: float = 0.0  # rate-of-turn sensor
    seed: int = 0


MANEUVER_SCHEMAS = {
    "zigzag_schema": ZigzagConfig,
    "turning_schema": TurningCircleConfig,
    "scripted_schema": ScriptedRudderConfig,
}

__all__ = [
    "MANEUVER_SCHEMAS",
    "ScriptedRudderConfig",
    "SensorsConfig",
    "SimulatorConfig",
    "TurningCircleConfig",
    "ZigzagConfig",
]
