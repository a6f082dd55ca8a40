"""Read, write and validate datasets of the PINE contract.

A dataset is a table (Parquet or CSV by file extension) with columns
``t`` [s], ``u``, ``v`` [m/s], ``r`` [rad/s], ``x``, ``y`` [m, North/East], ``psi`` [rad, unwrapped],
optional ``delta`` [rad], ``n`` [rps], ground truth ``X``, ``Y`` [N], ``N`` [N m], and EKF pseudo-labels
``X_ekf``, ``Y_ekf``, ``N_ekf``. Extra columns are kept. Metadata (ship, maneuver, dt, sensors, seed, ...)
travels in the Parquet schema metadata (key ``pine``) or, for CSV, in a sidecar ``<file>.json``.

Nothing is repaired silently: a file that breaks the contract raises :class:`DatasetError` naming
the file, the column and the row.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from pine.errors import InputError
from pine.schema import FORCES, OPTIONAL_COLUMNS, STATE_COLUMNS, TIME

_META_KEY = b"pine"


class DatasetError(InputError):
    """A dataset breaks the contract. The message names the file, the column and the row."""


def forces_of(table: pd.DataFrame, suffix: str = "") -> dict[str, np.ndarray]:
    """{"X", "Y", "N": the columns X<suffix>, Y<suffix>, N<suffix> of ``table`` as float arrays (n,)} [N, N, N m];
    ``suffix``: "" (the truth) or one of pine.schema's (EKF, RTS, PINE, PHYS)."""
    return {f: table[f + suffix].to_numpy(float) for f in FORCES}


def has_forces(table: pd.DataFrame, suffix: str = "") -> bool:
    """Whether ``table`` has the columns X<suffix>, Y<suffix>, N<suffix> (see :func:`forces_of`)."""
    return all(f + suffix in table.columns for f in FORCES)


def _sidecar(path: Path) -> Path:
    return path.with_name(path.name + ".json")


def write_dataset(df: pd.DataFrame, path: str | Path, metadata: dict[str, Any] | None = None) -> Path:
    """Write ``df`` to ``path`` (.parquet or .csv) with ``metadata`` (JSON-serialisable dict). Returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    meta_json = json.dumps(metadata or {}, default=_json_default)
    suffix = path.suffix.lower()
    if suffix == ".parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.Table.from_pandas(df.reset_index(drop=True), preserve_index=False)
        table = table.replace_schema_metadata(
            {**(table.schema.metadata or {}), _META_KEY: meta_json.encode()}
        )
        pq.write_table(table, path)
    elif suffix == ".csv":
        df.to_csv(path, index=False, float_format="%.17g")
        _sidecar(path).write_text(meta_json)
    else:
        raise DatasetError(str(path), f"unsupported extension {suffix!r}: use .parquet or .csv")
    return path


def _json_default(obj):
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def read_metadata(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    if path.suffix.lower() == ".parquet":
        import pyarrow.parquet as pq

        meta = pq.read_schema(path).metadata or {}
        return json.loads(meta[_META_KEY]) if _META_KEY in meta else {}
    side = _sidecar(path)
    return json.loads(side.read_text()) if side.exists() else {}


def read_dataset(
    path: str | Path, require_forces: bool = False, validate: bool = True
) -> tuple[pd.DataFrame, dict[str, Any]]:
    """Read a contract dataset. Returns (table, metadata). Raises DatasetError on any violation."""
    path = Path(path)
    source = str(path)
    if not path.exists():
        raise DatasetError(source, "no such file")
    suffix = path.suffix.lower()
    try:
        if suffix == ".parquet":
            df = pd.read_parquet(path)
        elif suffix == ".csv":
            df = pd.read_csv(path)
        else:
            raise DatasetError(source, f"unsupported extension {suffix!r}: use .parquet or .csv")
    except DatasetError:
        raise
    except Exception as exc:  # the library's own message, but with the file named
        raise DatasetError(source, f"cannot be read as {suffix[1:]}: {exc}") from exc
    meta = read_metadata(path)
    if validate:
        validate_dataset(df, source, require_forces=require_forces)
    return df, meta


def validate_dataset(df: pd.DataFrame, source: str = "<table>", require_forces: bool = False) -> None:
    """Check ``df`` against the contract; raise DatasetError naming file, column and row."""
    if len(df) == 0:
        raise DatasetError(source, "the table has no rows")
    required = [TIME, *STATE_COLUMNS, *(FORCES if require_forces else [])]
    for col in required:
        if col not in df.columns:
            raise DatasetError(source, f"required column is missing (have {list(df.columns)})", column=col)
    for col in [c for c in [TIME, *STATE_COLUMNS, *OPTIONAL_COLUMNS] if c in df.columns]:
        numeric_column(df, col, source)
    t = df[TIME].to_numpy(dtype=float)
    if len(t) < 3:
        raise DatasetError(source, f"needs at least 3 samples, has {len(t)}", column=TIME)
    check_time_axis(t, source)
    _check_angle_units(df, source)


def sample_interval(table: pd.DataFrame, source: str = "<table>") -> float:
    """The sample interval dt [s] of a run: the median step of its time column ``t``. Raises DatasetError naming
    ``source`` and the column when the times do not increase (the one home of a table's dt)."""
    dt = float(pd.Series(table[TIME], dtype=float).diff().median())
    if not dt > 0:
        raise DatasetError(source, f"the times do not increase (median step {dt})", column=TIME)
    return dt


def numeric_column(df: pd.DataFrame, col: str, source: str, missing_ok: bool = False) -> np.ndarray:
    """Column ``col`` of ``df`` as float64 (n,); a value that is not a finite number raises DatasetError naming
    the first such row. ``missing_ok``: an empty value (NaN, None) passes as NaN, a missing measurement."""
    values = pd.to_numeric(df[col], errors="coerce").to_numpy(dtype=float)
    bad = ~np.isfinite(values)
    if missing_ok:
        bad &= ~df[col].isna().to_numpy()
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        what = "a number (NaN marks a missing measurement)" if missing_ok else "a finite number"
        raise DatasetError(
            source,
            f"value {df[col].iloc[row]!r} is not {what} ({int(bad.sum())} such rows)",
            column=col,
            row=row,
        )
    return values


def check_time_axis(t: np.ndarray, source: str) -> None:
    """Raise DatasetError at the first sample of ``t`` (n,) [s] that does not increase strictly."""
    steps = np.diff(t)
    if (steps <= 0).any():
        row = int(np.flatnonzero(steps <= 0)[0]) + 1
        kind = "duplicated" if steps[row - 1] == 0 else "decreasing"
        raise DatasetError(
            source,
            f"time is {kind} ({t[row - 1]!r} then {t[row]!r}); 't' must increase strictly",
            column=TIME,
            row=row,
        )


def _check_angle_units(df: pd.DataFrame, source: str) -> None:
    """Detect psi or r given in degrees from the kinematic identity dpsi/dt = r."""
    t = df["t"].to_numpy(dtype=float)
    psi = df["psi"].to_numpy(dtype=float)
    r = df["r"].to_numpy(dtype=float)
    jumps = np.abs(np.diff(psi))
    if jumps.max() > math.pi:
        row = int(np.argmax(jumps)) + 1
        raise DatasetError(
            source,
            f"heading jumps by {jumps.max():.3g} rad between samples: psi must be in rad and unwrapped (not degrees, not wrapped to 0-360 or +-pi)",
            column="psi",
            row=row,
        )
    dpsi = np.gradient(psi, t)
    # only when dpsi/dt and r agree in shape (a unit error is a clean scale factor): with noisy voyage data
    # (gyro noise differentiated at 1 Hz, a noisy ROT sensor on a straight course) the ratio is noise
    if np.std(r) > 1e-6 and np.std(dpsi) > 1e-6 and np.corrcoef(dpsi, r)[0, 1] > 0.9:
        ratio = float(np.dot(dpsi, r) / np.dot(r, r))
        if 20.0 < ratio < 100.0:
            raise DatasetError(
                source, f"dpsi/dt is {ratio:.1f} x r: psi looks like degrees (it must be rad)", column="psi"
            )
        if 0.01 < ratio < 0.05:
            raise DatasetError(
                source, f"r is {1 / ratio:.1f} x dpsi/dt: r looks like deg/s (it must be rad/s)", column="r"
            )


def chronological_split(df: pd.DataFrame, train_fraction: float = 0.75) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Split a time series into (train, validation) in time order: first ``train_fraction`` and the rest."""
    if not 0.0 < train_fraction < 1.0:
        raise ValueError(f"train_fraction must be in (0, 1), got {train_fraction}")
    cut = int(round(len(df) * train_fraction))
    if cut < 3 or len(df) - cut < 3:
        raise ValueError(
            f"a {len(df)}-sample series is too short to split {train_fraction:.0%} / {1 - train_fraction:.0%}"
        )
    return df.iloc[:cut].reset_index(drop=True), df.iloc[cut:].reset_index(drop=True)
