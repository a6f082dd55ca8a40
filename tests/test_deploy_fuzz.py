"""Issue 12, fuzzing (hypothesis): the NMEA reader, the stream and the pyfunc input never crash, never give a
non-finite estimate, and account for every line, fix and row they drop.

Inputs: NMEA logs written by the project's writer (sentence clock, or a logger stamp before each line) with
random byte flips, truncations, binary lines, 1 MB lines, "not available" values with a valid checksum,
duplicated, swapped (shuffled) and deleted lines, and shifted time stamps; request tables of both pyfunc
schemas with NaN, null, inf, sentinels, text, huge numbers, ISO and millisecond times, duplicated and
shuffled time. Profile ``pine-fuzz``: 300 examples per target in the suite (``PINE_FUZZ_EXAMPLES`` to
change; ``PINE_FUZZ_EXAMPLES=2000`` is the long run), derandomized (the same cases on every run: CI reproducible), no deadline, no example database.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pine.deploy.soak import synthetic_log
from pine.voyage.nmea import NmeaAssembler, checksum, log_to_nmea

settings.register_profile(
    "pine-fuzz",
    max_examples=int(os.environ.get("PINE_FUZZ_EXAMPLES", "300")),
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=list(HealthCheck),
)
FUZZ = settings.get_profile("pine-fuzz")

_LOG = synthetic_log(8)  # 8 fixes, 24 lines: small cases, many of them
_PLAIN = log_to_nmea(_LOG)
_STAMPS = pd.to_datetime(_LOG["time"], utc=True)
_LOGGER = [
    _STAMPS.iloc[i // 3].strftime("%Y-%m-%dT%H:%M:%S.%fZ") + " " + line for i, line in enumerate(_PLAIN)
]
BASES = (_PLAIN, _LOGGER)
SENTINELS = ("511", "102.3", "360", "-128", "127", "91", "181", "", "NaN", "inf", "1e309", "-0", "9" * 40)
SHIFTS = (-365 * 86400.0, -3600.0, -30.0, -1.0, 0.5, 1.0, 30.0, 3600.0, 5 * 3600.0, 1e9)
HUGE = ("$GPRMC," + "9" * 1_000_000, b"\x07" * 1_000_000)  # 1 MB lines: a sentence that never ends, noise
LINE = st.integers(0, 10**6)
mutation = st.one_of(  # (kind, line, parameter): each kind draws only what it uses
    *[st.tuples(st.just("flip"), LINE, st.tuples(st.integers(0, 10**6), st.integers(0, 255)))] * 4,
    *[st.tuples(st.just("truncate"), LINE, st.integers(0, 10**6))] * 2,
    *[st.tuples(st.just("binary"), LINE, st.binary(max_size=96))] * 2,
    st.tuples(st.just("huge"), LINE, st.sampled_from(HUGE)),
    *[st.tuples(st.just("sentinel"), LINE, st.tuples(st.integers(0, 20), st.sampled_from(SENTINELS)))] * 2,
    st.tuples(st.just("duplicate"), LINE, st.none()),
    *[st.tuples(st.just("swap"), LINE, LINE)] * 2,
    *[st.tuples(st.just("shift"), LINE, st.sampled_from(SHIFTS))] * 2,
    st.tuples(st.just("delete"), LINE, st.none()),
)
nmea_case = st.tuples(st.integers(0, len(BASES) - 1), st.lists(mutation, max_size=6))


def _with_sentinel(line: str, field: int, value: str) -> str:
    """Field ``field`` of the sentence replaced, checksum recomputed: the value reaches the decoder."""
    head, _, sentence = line.rpartition(" ") if " $" in line else ("", "", line)
    body = sentence[1:].split("*")[0].split(",")
    body[1 + field % max(len(body) - 1, 1)] = value
    text = ",".join(body)
    return (head + " " if head else "") + f"${text}*{checksum(text)}"


def _shifted(line: str, seconds: float) -> str:
    if " $" not in line:
        return line
    stamp, rest = line.split(" ", 1)
    try:
        t = pd.Timestamp(stamp) + pd.Timedelta(seconds=seconds)
    except (ValueError, OverflowError):
        return line
    return t.strftime("%Y-%m-%dT%H:%M:%S.%fZ") + " " + rest


def build(case) -> list[str | bytes]:
    base, mutations = case
    lines: list[str | bytes] = list(BASES[base])
    for kind, i, arg in mutations:
        if not lines:
            break
        i %= len(lines)
        line = lines[i]
        text = line if isinstance(line, str) else line.decode("latin-1")
        if kind == "flip" and text:
            k = arg[0] % len(text)
            lines[i] = (text[:k] + chr(arg[1]) + text[k + 1 :]).encode("latin-1")
        elif kind == "truncate":
            lines[i] = text[: arg % (len(text) + 1)]
        elif kind in ("binary", "huge"):
            lines.insert(i, arg)
        elif kind == "sentinel" and text.count(",") > 1 and "$" in text:
            lines[i] = _with_sentinel(text, *arg)
        elif kind == "duplicate":
            lines.insert(i, line)
        elif kind == "swap":
            k = arg % len(lines)
            lines[i], lines[k] = lines[k], lines[i]
        elif kind == "shift":
            lines[i] = _shifted(text, arg)
        elif kind == "delete":
            del lines[i]
    return lines


def _fix_ok(f) -> bool:
    values = (f.time, f.lat, f.lon, f.sog, f.cog, f.hdg) + ((f.rot,) if f.rot is not None else ())
    return all(math.isfinite(v) for v in values) and abs(f.lat) <= 90 and abs(f.lon) <= 180


@pytest.mark.slow
@FUZZ
@given(nmea_case)
def test_fuzz_nmea_reader_accounts_for_every_line(case):
    lines = build(case)
    asm = NmeaAssembler()
    fixes = list(asm.feed_many(lines))
    rep = asm.report()
    assert rep["lines"] == len(lines) == rep["blank"] + rep["used"] + rep["ignored"] + rep["bad_total"]
    assert rep["fixes"] == len(fixes) and all(_fix_ok(f) for f in fixes)


@pytest.fixture(scope="module")
def estimator(stream_model):
    from pine.deploy.frame import FrameSpec
    from pine.deploy.streaming import ForceStep, StreamingEstimator

    step = ForceStep(stream_model["model"], "torch")  # built once: the fuzz cases share it

    def make():
        est = StreamingEstimator(stream_model["model"], FrameSpec(origin="first"), dt=1.0)
        est.step = step
        return est

    return make


@pytest.mark.slow
@FUZZ
@given(nmea_case)
def test_fuzz_stream_gives_finite_estimates_and_counts_every_fix(estimator, case):
    lines = build(case)
    asm = NmeaAssembler()
    est = estimator()
    out = list(est.estimates(lines, asm))
    s = est.stats.summary()
    assert np.isfinite(np.array(out, dtype=float).ravel()).all()  # t, X, Y, N and the std of each
    assert s["estimates"] == len(out) and s["fixes"] == asm.report()["fixes"]
    dropped = sum(v for k, v in s.items() if k.startswith("invalid_")) + s["time_repeat"] + s["time_back"]
    assert s["fixes"] == s["fixes_used"] + dropped
    back = int(np.sum(np.diff([e[0] for e in out]) <= 0)) if len(out) > 1 else 0
    assert (
        back <= s["time_resync"] + s["time_outlier"]
    )  # estimates go back only to a new or restored timeline


SPECIAL = (math.nan, math.inf, -math.inf, None, 511.0, 102.3, 360.0, -128.0, 127.0, 91.0, 181.0, 1e300)
SPECIAL += (-1e300, "abc", "", True, "1e3")
PLAUSIBLE = {
    "u": (4.0, 9.0),
    "v": (-0.5, 0.5),
    "r": (-0.01, 0.01),
    "lat": (37.2, 37.4),
    "lon": (126.3, 126.5),
    "sog": (0.0, 18.0),
    "cog": (0.0, 360.0),
    "hdg": (0.0, 360.0),
    "rot": (-30.0, 30.0),
}


@st.composite
def request(draw):
    """A request table: states (t, u, v, r) or voyage fields, mostly plausible, some cells special, its time
    column regular, jittered, duplicated, shuffled, in ms or as ISO text."""
    voyage = draw(st.booleans())
    n = draw(st.integers(0, 10))
    columns = ["time", "lat", "lon", "sog", "cog", "hdg", "rot"] if voyage else ["t", "u", "v", "r"]
    if voyage and draw(st.booleans()):
        columns.remove("rot")
    if draw(st.integers(0, 19)) == 0:  # now and then a column is missing
        columns.remove(draw(st.sampled_from(columns)))
    cells = {}
    for c in columns:
        if c in ("t", "time"):
            t = (1.7e9 if c == "time" else 0.0) + np.arange(n, dtype=float)
            how = draw(st.sampled_from(["regular"] * 4 + ["jitter", "dup", "shuffle", "ms", "iso"]))
            if how == "jitter":
                t = t + np.array(draw(st.lists(st.floats(-0.5, 0.5), min_size=n, max_size=n)))
            elif how == "dup" and n > 1:
                t[draw(st.integers(1, n - 1))] = t[0]
            elif how == "shuffle":
                t = np.array(draw(st.permutations(list(t))))
            elif how == "ms":
                t = t * 1e3
            values = list(t)
            if how == "iso" and c == "time":
                values = [pd.Timestamp(v, unit="s", tz="UTC").isoformat() for v in t]
        else:
            lo, hi = PLAUSIBLE[c]
            values = draw(st.lists(st.floats(lo, hi), min_size=n, max_size=n))
        cells[c] = values
    if n and columns:  # a few special cells, drawn in one go
        for k, value in draw(
            st.lists(st.tuples(st.integers(0, n * len(columns) - 1), st.sampled_from(SPECIAL)), max_size=4)
        ):
            cells[columns[k % len(columns)]][k // len(columns)] = value
    return pd.DataFrame(cells, columns=columns), draw(st.sampled_from(["refuse", "skip"]))


@pytest.fixture(scope="module")
def pyfunc(stream_model):
    from types import SimpleNamespace

    from pine.deploy.pyfunc import ARTIFACT, PinePyfunc

    model = PinePyfunc()
    model.load_context(SimpleNamespace(artifacts={ARTIFACT: str(stream_model["dir"])}))
    return model


@pytest.mark.slow
@FUZZ
@given(request())
def test_fuzz_pyfunc_refuses_with_a_message_or_answers_finite_rows(pyfunc, case):
    from mlflow.exceptions import MlflowException

    table, on_invalid = case
    try:
        out = pyfunc.predict(None, table, params={"on_invalid": on_invalid})
    except MlflowException as exc:  # the served model's HTTP 400: the message names the rule
        assert exc.error_code == "INVALID_PARAMETER_VALUE" and "[rule " in exc.message
        return
    forces = out[["X", "Y", "N"]].to_numpy()
    assert len(out) and np.isfinite(forces).all()
    rows = out["row"].to_numpy()
    assert np.all(np.diff(rows) > 0) and rows[0] >= 0 and rows[-1] < len(table)
    assert len(out) + sum(out.attrs["dropped"].values()) == len(table)  # every row estimated or counted
    if on_invalid == "refuse":  # nothing left out but the history window's warm-up
        assert set(out.attrs["dropped"]) <= {"warmup"}
