"""Line sources for ``pine estimate``: standard input, a file (at its own pace or as fast as possible), UDP.

Every source yields :class:`Line` s (``str`` without the trailing newline, with the time it was received)
and stops on end of input (file, stdin) or after ``idle_timeout`` seconds without a datagram (UDP; None waits
for ever, Ctrl-C ends it).
"""

from __future__ import annotations

import socket
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

from pine.errors import ConfigError
from pine.voyage.nmea.assemble import NmeaAssembler


class Line(str):
    """A received line: the text, and ``received``, ``time.perf_counter()`` when it arrived (a UDP datagram's
    arrival, a line read): where the stream's end-to-end latency starts."""

    received: float

    def __new__(cls, text: str, received: float | None = None):
        line = super().__new__(cls, text)
        line.received = time.perf_counter() if received is None else received
        return line


def stdin_lines() -> Iterator[str]:
    """Lines of standard input as they arrive (line-buffered: each line is handled before the next is read)."""
    while True:
        line = sys.stdin.readline()
        if not line:
            return
        yield Line(line.rstrip("\r\n"))


def file_lines(
    path: str | Path,
    pace: str = "fast",
    speed: float = 1.0,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> Iterator[str]:
    """Lines of an NMEA file. ``pace="fast"``: as fast as they can be read. ``pace="realtime"``: each line is
    released when its stream time (the clock rule of :mod:`pine.voyage.nmea`) is due, divided by
    ``speed`` (2.0 plays twice as fast), so the file replays the ship's own timing."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"NMEA file {path} does not exist")
    if pace not in ("fast", "realtime"):
        raise ConfigError(f"source.pace={pace!r}: choose 'fast' or 'realtime'")
    if speed <= 0:
        raise ConfigError(f"source.speed must be > 0, got {speed}")
    clocker = NmeaAssembler(require_checksum=False)  # only to read the stream time of each line
    t0_stream = t0_wall = None
    with open(path, encoding="ascii", errors="replace") as fh:
        for line in fh:
            line = line.rstrip("\r\n")
            if pace == "realtime":
                clocker.feed(line)
                t = clocker.now()
                if t is not None:
                    if t0_stream is None:
                        t0_stream, t0_wall = t, clock()
                    wait = t0_wall + (t - t0_stream) / speed - clock()
                    if wait > 0:
                        sleep(wait)
            yield Line(line)


def udp_lines(
    port: int,
    host: str = "127.0.0.1",
    idle_timeout: float | None = None,
    bufsize: int = 65535,
    ready: Callable[[int], None] | None = None,
) -> Iterator[str]:
    """NMEA lines broadcast over UDP (one or more sentences per datagram, the IEC 61162-450 / common
    onboard practice). Binds ``host:port`` (port 0 picks a free port, passed to ``ready``)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind((host, int(port)))
        sock.settimeout(idle_timeout)
        if ready is not None:
            ready(sock.getsockname()[1])
        while True:
            try:
                data, _ = sock.recvfrom(bufsize)
            except TimeoutError:
                return
            received = time.perf_counter()
            for line in data.decode("ascii", errors="replace").splitlines():
                if line.strip():
                    yield Line(line, received)
    finally:
        sock.close()


def open_source(
    kind: str,
    path: str | None = None,
    pace: str = "fast",
    speed: float = 1.0,
    port: int = 10110,
    host: str = "127.0.0.1",
    idle_timeout: float | None = None,
) -> Iterator[str]:
    """The source named by ``source.kind``: ``stdin``, ``file`` (``path``, ``pace``, ``speed``) or ``udp``."""
    if kind == "stdin":
        return stdin_lines()
    if kind == "file":
        if not path:
            raise ConfigError("source.kind=file needs source.path=<NMEA file>")
        return file_lines(path, pace=pace, speed=speed)
    if kind == "udp":
        return udp_lines(
            port,
            host=host,
            idle_timeout=idle_timeout,
            ready=lambda p: print(
                f"pine estimate: listening for NMEA on udp {host}:{p}", file=sys.stderr, flush=True
            ),
        )
    raise ConfigError(f"source.kind={kind!r}: choose stdin, file or udp")
