"""Clocks of flight logs: GPS time -> UTC, and an autopilot's boot clock -> UTC.

Every time this package hands out is UTC as float seconds since the Unix epoch
(1970-01-01T00:00:00Z), float64: at today's epochs that resolves 0.24 microseconds.
"""
from __future__ import annotations

import math
from datetime import datetime, timezone

import numpy as np

from ...errors import InvalidParameter

#: GPS time started 1980-01-06T00:00:00 UTC (Unix seconds)
GPS_EPOCH_UNIX_S = 315964800.0
#: UTC instants (Unix s) from which GPS time ran ahead of UTC by 1, 2, ... 18 s (IERS
#: Bulletin C; GPS has no leap seconds). 18 s holds from 2017-01-01 on; no leap second
#: has been announced since.
LEAP_SECOND_STARTS_UNIX_S = tuple(
    datetime(y, m, 1, tzinfo=timezone.utc).timestamp() for y, m in (
        (1981, 7), (1982, 7), (1983, 7), (1985, 7), (1988, 1), (1990, 1), (1991, 1), (1992, 7), (1993, 7),
        (1994, 7), (1996, 1), (1997, 7), (1999, 1), (2006, 1), (2009, 1), (2012, 7), (2015, 7), (2017, 1)))

#: plausible UTC range of a flight log (Unix s): 2000-01-01 .. 2100-01-01
MIN_UTC_S = 946684800.0
MAX_UTC_S = 4102444800.0


def gps_to_utc(week, ms):
    """GPS week number and milliseconds of the week -> UTC (Unix seconds), leap seconds
    removed (GPS - UTC = n s after the n-th leap second since 1980). Arrays or scalars."""
    gps = GPS_EPOCH_UNIX_S + np.asarray(week, np.float64) * 604800.0 + np.asarray(ms, np.float64) * 1e-3
    leaps = np.zeros_like(gps)
    for n, start in enumerate(LEAP_SECOND_STARTS_UNIX_S, 1):
        # in GPS time the n-th leap second starts at its UTC instant + n s
        leaps = np.where(gps >= start + n, float(n), leaps)
    return gps - leaps


def plausible_utc(t) -> np.ndarray:
    """Mask of times (Unix s) between 2000 and 2100: a clock that was set."""
    t = np.asarray(t, np.float64)
    return np.isfinite(t) & (t >= MIN_UTC_S) & (t <= MAX_UTC_S)


def boot_offset(boot_s, utc_s, what: str) -> float:
    """The offset (s) with utc = boot + offset, from pairs of one boot's clock readings:
    the median of utc - boot over the pairs whose UTC is plausible (robust to a late
    sample; the drift of an autopilot's crystal, ~20 ppm, is 36 ms an hour and ignored).
    Raises InvalidParameter("log") when no pair has a set clock."""
    boot = np.asarray(boot_s, np.float64)
    utc = np.asarray(utc_s, np.float64)
    ok = plausible_utc(utc) & np.isfinite(boot)
    if not np.any(ok):
        raise InvalidParameter("log", f"has no UTC time ({what}): the log cannot be placed in time")
    return float(np.median(utc[ok] - boot[ok]))


def iso_utc(t: float) -> str:
    """Unix seconds -> ISO 8601 UTC with microseconds and a Z."""
    return datetime.fromtimestamp(t, tz=timezone.utc).isoformat().replace("+00:00", "Z")


def utc_seconds(value, field: str) -> float:
    """A time given as a timezone-aware datetime, an ISO 8601 string with a UTC offset, or
    Unix seconds -> Unix seconds. A time without an offset is refused: in a search
    whether it is local time or UTC matters."""
    if isinstance(value, str):
        try:
            value = datetime.fromisoformat(value.strip().replace("Z", "+00:00").replace("z", "+00:00"))
        except ValueError:
            raise InvalidParameter(field, f"must be an ISO 8601 time, got {value!r}") from None
    if isinstance(value, datetime):
        if value.tzinfo is None or value.utcoffset() is None:
            raise InvalidParameter(field, f"needs a UTC offset (e.g. 2024-05-01T10:00:00Z), got {value.isoformat()}")
        t = value.timestamp()
    elif isinstance(value, np.datetime64):
        t = float(value.astype("datetime64[us]").astype(np.int64)) * 1e-6  # numpy datetimes are UTC
    elif isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool):
        t = float(value)
    else:
        raise InvalidParameter(field, f"must be a UTC time (aware datetime, ISO 8601 or Unix seconds), got {value!r}")
    if not (math.isfinite(t) and MIN_UTC_S <= t <= MAX_UTC_S):
        raise InvalidParameter(field, f"must be a UTC time between 2000 and 2100, got {value!r}")
    return t
