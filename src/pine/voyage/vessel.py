"""The ship of a log that comes without a ship config: particulars from AIS static data, mass estimated.

``pine voyage data.path=FILE`` without ``ship=`` (``data=auto`` chooses no ship option) takes the ship from the
log itself (:func:`ship_from_log`), in this order:

1. **AIS static data** of the vessel: message type 5 (``to_bow + to_stern`` = L, ``to_port + to_starboard`` = B,
   ``draught`` = d, ship type), type 24 part B (dimensions and type, no draught), or the static columns of a
   DMA / MarineCadastre CSV (``Length``, ``Width``, ``Draught``, ``Ship type``). AIS gives the length overall,
   which is used as L (L_pp is not broadcast).
2. What AIS does not give is **assumed by ship type** (:data:`HULL_FORMS`): the block coefficient C_b, and B or d
   from the type's usual L/B and B/d.
3. A log with no static data at all (own-ship NMEA 0183 or NMEA 2000) gets L from its **cruising speed** at an
   assumed Froude number, Fn = U / sqrt(g L) = 0.25 (the service Froude number of displacement ships is
   0.15-0.30), and B, d, C_b from the "unknown" hull form: forces then scale with a guessed mass, so the notes say
   it loudly and `ship=<option>` is the remedy.

The mass properties follow :func:`pine.ship.estimate_mass_properties` (m = rho C_b L B d, I_zz = m (0.25 L)^2,
x_G = 0). Every value and where it came from is returned as plain-words notes for ``voyage_notes.txt`` and as
flat ``ship_from_log.*`` parameters for MLflow.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from pine.errors import ConfigError, VoyageInputError
from pine.schema import KNOT
from pine.ship import Ship

G = 9.81  # [m/s^2]
ASSUMED_FROUDE = 0.25  # service Froude number assumed when nothing else is known about the ship
K_ZZ_OVER_L = 0.25  # radius of gyration / L (merchant hulls; pine.ship.estimate_mass_properties)


@dataclass(frozen=True)
class HullForm:
    """Typical hull proportions of one AIS ship-type family (textbook ranges: Watson, *Practical Ship Design*,
    and Barrass, *Ship Design and Performance*): block coefficient, L/B and B/d."""

    name: str
    C_b: float
    L_over_B: float
    B_over_d: float


# AIS ship type (ITU-R M.1371 table 53) -> hull form; the first matching range wins.
HULL_FORMS: tuple[tuple[range, HullForm], ...] = (
    (range(30, 31), HullForm("fishing", 0.55, 4.5, 2.5)),
    (range(31, 33), HullForm("towing", 0.55, 3.2, 2.3)),
    (range(52, 53), HullForm("tug", 0.55, 3.2, 2.3)),
    (range(36, 38), HullForm("sailing / pleasure craft", 0.40, 3.2, 3.5)),
    (range(40, 50), HullForm("high-speed craft", 0.45, 5.0, 4.0)),
    (range(50, 60), HullForm("special craft (pilot, SAR, tender, law enforcement)", 0.50, 4.0, 3.0)),
    (range(60, 70), HullForm("passenger ship / ferry", 0.55, 5.0, 4.0)),
    (range(70, 80), HullForm("cargo ship", 0.70, 6.5, 2.7)),
    (range(80, 90), HullForm("tanker", 0.80, 5.5, 2.8)),
)
UNKNOWN_HULL = HullForm("unknown type", 0.60, 5.0, 3.0)


def hull_form(ship_type: int | None) -> HullForm:
    """The hull form of an AIS ship type (None or an unlisted type: :data:`UNKNOWN_HULL`)."""
    if ship_type is not None:
        for codes, form in HULL_FORMS:
            if int(ship_type) in codes:
                return form
    return UNKNOWN_HULL


@dataclass
class VesselInfo:
    """AIS static data of one vessel (None where not broadcast): MMSI, name, AIS ship type, length overall L,
    beam B, draught d [m], and where they came from (``source``)."""

    mmsi: int | None = None
    name: str | None = None
    ship_type: int | None = None
    length: float | None = None
    beam: float | None = None
    draught: float | None = None
    source: str = ""

    def merge(self, other: VesselInfo) -> VesselInfo:
        """Fill this record's gaps from ``other`` (types 5 and 24 of the same vessel complete each other)."""
        for key in ("mmsi", "name", "ship_type", "length", "beam", "draught"):
            if getattr(self, key) is None and getattr(other, key) is not None:
                setattr(self, key, getattr(other, key))
                if other.source and other.source not in self.source:
                    self.source = f"{self.source}, {other.source}" if self.source else other.source
        return self


def positive_or_none(value) -> float | None:
    try:
        v = float(value)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) and v > 0 else None


def from_ais_message(msg: dict, source: str) -> VesselInfo:
    """The static data of a decoded AIS message (pyais ``asdict()`` of type 5 or 24)."""
    bow, stern = positive_or_none(msg.get("to_bow")), positive_or_none(msg.get("to_stern"))
    port, stbd = positive_or_none(msg.get("to_port")), positive_or_none(msg.get("to_starboard"))
    name = str(msg.get("shipname") or "").strip(" @") or None
    ship_type = msg.get("ship_type")
    return VesselInfo(
        mmsi=int(msg["mmsi"]) if msg.get("mmsi") is not None else None,
        name=name,
        ship_type=int(ship_type) if ship_type not in (None, 0) else None,
        length=(bow or 0.0) + (stern or 0.0) or None,
        beam=(port or 0.0) + (stbd or 0.0) or None,
        draught=positive_or_none(msg.get("draught")),
        source=source,
    )


def slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "_", text.lower()).strip("_") or "vessel"


def cruising_speed(sog_kn: np.ndarray, min_speed_kn: float = 2.0) -> float | None:
    """Median SOG [kn] of the fixes above ``min_speed_kn`` (the ship underway), or None."""
    sog = np.asarray(sog_kn, float)
    sog = sog[np.isfinite(sog) & (sog > min_speed_kn)]
    return float(np.median(sog)) if len(sog) else None


# main dimensions a user may give of a ship otherwise derived from the log (voyage.ship_given; ship.L=... alone)
SHIP_GIVEN_KEYS = ("L", "B", "d", "C_b")
FROUDE_RANGE = (0.15, 0.30)  # service Froude numbers of displacement ships: the spread of the L guess
# 1-sigma relative spread of an assumed hull-form value between ships of one type (textbook ranges)
RATIO_SPREAD = 0.2  # L/B, B/d
C_B_SPREAD = 0.15


def _given(given, source: str) -> dict[str, float]:
    out = {str(k): float(v) for k, v in dict(given or {}).items()}
    unknown = sorted(set(out) - set(SHIP_GIVEN_KEYS))
    if unknown:
        raise ConfigError(
            f"ship.{unknown[0]}: a ship derived from the log ({source}) takes only {', '.join(SHIP_GIVEN_KEYS)}; "
            "give ship=<option> for a full ship config"
        )
    bad = [k for k, v in out.items() if not (math.isfinite(v) and v > 0)]
    if bad:
        raise ConfigError(f"ship.{bad[0]}={out[bad[0]]}: must be a positive number")
    return out


def _mass_spread(L_guessed: bool, B_assumed: bool, d_assumed: bool, C_b_assumed: bool) -> float:
    """1-sigma relative uncertainty of m = rho C_b L B d from the guessed and assumed factors (log-normal
    sum: B = L / (L/B) and d = B / (B/d) carry the uncertainty of what they are scaled from)."""
    # L ~ Fn^-2, the Froude range read as +-2 sigma: sigma of ln L = ln((hi/lo)^2) / 4
    sigma_L = math.log((FROUDE_RANGE[1] / FROUDE_RANGE[0]) ** 2) / 4.0 if L_guessed else 0.0
    # exponent of each factor in m: L (1 + 1 if B scaled + 1 if d scaled), 1/(L/B), 1/(B/d)
    n_L = 1 + int(B_assumed) + int(d_assumed)
    var = (n_L * sigma_L) ** 2 + (C_B_SPREAD if C_b_assumed else 0.0) ** 2
    var += ((1 + int(d_assumed)) * RATIO_SPREAD) ** 2 if B_assumed else 0.0
    var += RATIO_SPREAD**2 if d_assumed else 0.0
    return math.expm1(math.sqrt(var))


def ship_from_log(
    info: VesselInfo | None,
    sog_kn: np.ndarray,
    min_speed_kn: float = 2.0,
    *,
    source: str,
    given: dict | None = None,
):
    """(pine.ship.Ship, notes, params): the ship of a log without a ship config (module docstring).

    ``info``: the vessel's AIS static data or None; ``sog_kn``: the log's SOG, for the cruising speed (U0) and,
    when no length is known, the Froude-number guess of L; ``source``: the log file, named by a refusal;
    ``given``: what the user knows (``voyage.ship_given``: L, B, d [m], C_b), which wins over AIS and the guess;
    what it leaves out is scaled from it by the hull form and flagged GUESSED. The notes end with how uncertain
    the guess is (the range of L, the relative spread of the mass).
    """
    info = info or VesselInfo()
    given = _given(given, source)
    form = hull_form(info.ship_type)
    u_kn = cruising_speed(sog_kn, min_speed_kn)
    notes: list[str] = []
    where = info.source or "no AIS static data"
    L, B, d = given.get("L", info.length), given.get("B", info.beam), given.get("d", info.draught)
    L_guessed = L is None
    basis = "the given L (ship.L)" if "L" in given else "L"
    if "L" in given:
        notes.append(f"L = {L:g} m GIVEN (ship.L); the rest of the ship is derived from it and the log")
    elif L is None:
        if u_kn is None:
            raise VoyageInputError(
                source,
                "no ship config, no AIS static data and no fix underway to guess the ship from: give ship=...",
            )
        L = float(np.clip((u_kn * KNOT) ** 2 / (ASSUMED_FROUDE**2 * G), 5.0, 400.0))
        notes.append(
            f"SHIP UNKNOWN (no ship= given, {where}): L = {L:.1f} m GUESSED from the cruising speed {u_kn:.1f} kn at "
            f"an ASSUMED Froude number {ASSUMED_FROUDE:g}; the forces scale with this guessed size: give ship=<option> "
            "for real values (or ship.L=<m> alone: the rest is scaled from it)"
        )
    else:
        notes.append(f"ship from AIS static data ({where}): length overall {L:g} m used as L")
    word = "GUESSED, scaled from " + basis if "L" in given else "ASSUMED"
    B_assumed, d_assumed = B is None, d is None
    if B is None:
        B = L / form.L_over_B
        notes.append(f"B = L / {form.L_over_B:g} = {B:.2f} m {word} (usual L/B of hull form {form.name!r})")
    else:
        notes.append(f"B = {B:g} m {'GIVEN (ship.B)' if 'B' in given else 'from AIS'}")
    if d is None:
        d = B / form.B_over_d
        notes.append(f"d = B / {form.B_over_d:g} = {d:.2f} m {word} (usual B/d of hull form {form.name!r})")
    else:
        notes.append(
            f"d = {d:g} m {'GIVEN (ship.d)' if 'd' in given else 'from AIS (the draught the crew entered)'}"
        )
    C_b = given.get("C_b", form.C_b)
    type_text = f"AIS ship type {info.ship_type}" if info.ship_type is not None else "ship type not broadcast"
    c_b_text = "GIVEN (ship.C_b)" if "C_b" in given else f"ASSUMED for hull form {form.name!r} ({type_text})"
    notes.append(f"C_b = {C_b:g} {c_b_text}; k_zz = {K_ZZ_OVER_L:g} L, x_G = 0 ASSUMED")
    name = slug(info.name) if info.name else (f"mmsi{info.mmsi}" if info.mmsi else "log_vessel")
    label = f"{info.name or name} (from the log, estimated mass)"
    ship = Ship(
        name=name,
        label=label,
        L=float(L),
        B=float(B),
        d=float(d),
        C_b=C_b,
        k_zz_over_L=K_ZZ_OVER_L,
        U0_kn=round(u_kn, 2) if u_kn is not None else None,
    )
    notes.append(f"mass {ship.notes.get('mass_assumption', '')}")
    if u_kn is not None:
        notes.append(f"U0 = {u_kn:.2f} kn: the median SOG underway")
    spread = _mass_spread(L_guessed, B_assumed, d_assumed, "C_b" not in given)
    size = f"about {100 * spread:.0f} %" if spread < 1.0 else f"a factor of about {1.0 + spread:.1f}"
    uncertain = f"the mass is uncertain by {size} (1 sigma"
    if L_guessed:
        lo, hi = ((u_kn * KNOT) ** 2 / (fn**2 * G) for fn in reversed(FROUDE_RANGE))
        uncertain = (
            f"L could be {lo:.0f} .. {hi:.0f} m (Froude number {FROUDE_RANGE[0]:g}-{FROUDE_RANGE[1]:g}); "
            + uncertain
        )
    parts = [("L/B", B_assumed), ("B/d", d_assumed)]
    assumed = [f"{name} +-{100 * RATIO_SPREAD:.0f} %" for name, on in parts if on]
    assumed += [f"C_b +-{100 * C_B_SPREAD:.0f} %"] if "C_b" not in given else []
    notes.append(
        f"uncertainty: {uncertain}{'; ' + ', '.join(assumed) if assumed else ''})"
        if spread
        else "uncertainty: the main dimensions are known; the mass is exact up to rho C_b L B d"
    )
    params = {
        "ship_from_log.name": name,
        "ship_from_log.source": "ship.L given"
        if "L" in given
        else (where if info.length is not None else "guessed from the cruising speed"),
        "ship_from_log.ship_type": info.ship_type if info.ship_type is not None else "unknown",
        "ship_from_log.L": round(float(L), 3),
        "ship_from_log.B": round(float(B), 3),
        "ship_from_log.d": round(float(d), 3),
        "ship_from_log.C_b": C_b,
        "ship_from_log.m_rel_uncertainty": round(spread, 3),
        "ship_from_log.m": float(ship.m),
        "ship_from_log.I_zz": float(ship.I_zz),
    }
    return ship, notes, params


# The DMA CSV writes the AIS ship type as text: the first code of each family (ITU-R M.1371 table 53).
DMA_SHIP_TYPES = {
    "fishing": 30,
    "towing": 31,
    "towing long/wide": 32,
    "dredging": 33,
    "diving": 34,
    "military": 35,
    "sailing": 36,
    "pleasure": 37,
    "hsc": 40,
    "pilot": 50,
    "sar": 51,
    "tug": 52,
    "port tender": 53,
    "anti-pollution": 54,
    "law enforcement": 55,
    "medical": 58,
    "passenger": 60,
    "cargo": 70,
    "tanker": 80,
    "other": 90,
}


def ship_type_code(value) -> int | None:
    """An AIS ship type from a number or the DMA text (``Passenger`` -> 60); None when unknown."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return None
    text = str(value).strip()
    if text.isdigit():
        return int(text) or None
    return DMA_SHIP_TYPES.get(text.lower())


def vessel_list(counts, names: dict | None = None, limit: int = 10) -> str:
    """``219000734 (ANE LAESOE): 735 reports; ...``: the vessels of a file, most reports first."""
    names = names or {}
    items = sorted(counts.items(), key=lambda kv: (-kv[1], kv[0]))
    text = "; ".join(
        f"{mmsi}{f' ({names[mmsi]})' if names.get(mmsi) else ''}: {n} reports" for mmsi, n in items[:limit]
    )
    return text + (f"; and {len(items) - limit} more" if len(items) > limit else "")
