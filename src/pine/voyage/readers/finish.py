"""The last step of every voyage log reader: sentinels to NaN, bad and incomplete fixes dropped, counted."""

from __future__ import annotations

import logging

import numpy as np
import pandas as pd

from pine.errors import VoyageInputError
from pine.schema import LOG_COLUMNS, LOG_OPTIONAL
from pine.voyage.readers.report import ReadReport

# AIS "not available" codes (ITU-R M.1371): become NaN.
AIS_SENTINELS = {
    "hdg": (511.0,),
    "sog": (102.3,),
    "cog": (360.0,),
    "rot": (-128.0, 127.0, -127.0),
    "lat": (91.0,),
    "lon": (181.0,),
}


def _missing_sentinels(df: pd.DataFrame) -> pd.DataFrame:
    for col, codes in AIS_SENTINELS.items():
        if col in df:
            df.loc[df[col].isin(codes), col] = np.nan
    if "sog" in df:
        df.loc[df["sog"] > 102.25, "sog"] = np.nan  # 102.3 kn (and float variants of it) = n/a
    return df


def _finish(
    df: pd.DataFrame, report: ReadReport, ais_sentinels: bool = True
) -> tuple[pd.DataFrame, ReadReport]:
    """Sentinels to NaN, drop fixes that lack a required value or are out of range (counted), check non-empty.

    ``ais_sentinels=False`` for NMEA 0183, whose assembler has its own limits (ROT 127 deg/min is a rate there).
    """
    src = report.source
    for col in LOG_COLUMNS:
        if col not in df:
            df[col] = np.nan
    optional = [c for c in LOG_OPTIONAL if c in df and df[c].notna().any()]
    df = df[[*LOG_COLUMNS, *optional]].copy()
    if ais_sentinels:
        df = _missing_sentinels(df)
    bad_lat = df["lat"].notna() & (df["lat"].abs() > 90)
    bad_lon = df["lon"].notna() & (df["lon"].abs() > 180)
    for name, bad, rng in (
        ("lat_out_of_range", bad_lat, "-90..90"),
        ("lon_out_of_range", bad_lon, "-180..180"),
    ):
        if bad.any():
            row = int(np.flatnonzero(bad.to_numpy())[0])
            col = name[:3]
            report.note(
                f"{int(bad.sum())} fixes with {col} outside {rng} deg dropped (first at row {row}: {df[col].iloc[row]!r})",
                logging.WARNING,
            )
    keep = ~(bad_lat | bad_lon)
    report.drop("lat_out_of_range", int(bad_lat.sum()))
    report.drop("lon_out_of_range", int((bad_lon & ~bad_lat).sum()))
    df = df[keep]
    for col in ("time", "lat", "lon", "hdg", "sog"):
        miss = df[col].isna()
        report.drop(f"missing_{col}", int(miss.sum()))
        df = df[~miss]
    # COG is undefined when the ship does not move: keep such fixes (u = SOG, v = 0 later), drop the others.
    miss_cog = df["cog"].isna()
    still = miss_cog & (df["sog"] < 0.05)
    df.loc[still, "cog"] = df.loc[still, "hdg"]
    report.drop("missing_cog", int((miss_cog & ~still).sum()))
    if still.any():
        report.repaired["cog_from_heading"] += int(still.sum())
    if still.any():
        report.note(f"{int(still.sum())} fixes at SOG 0 without COG: COG set to the heading (v = 0)")
    df = df[~(miss_cog & ~still)].reset_index(drop=True)
    for col in ("cog", "hdg"):
        df[col] = np.mod(df[col].to_numpy(dtype=float), 360.0)
    report.kept = len(df)
    if report.kept == 0:
        raise VoyageInputError(src, f"no usable fix after reading ({report.summary()})")
    report.note(report.summary())
    return df, report
