"""Flight logs -> what was flown: read a MAVLink ``.tlog``, an ArduPilot DataFlash ``.bin``,
a PX4 ``.ulg`` or a GPX track into a :class:`Track` (:func:`read_log`), and turn it into the
:class:`~pde_search.model.looks.Looks` the flight took (:func:`flown_looks`).

All times are UTC, float seconds since the Unix epoch."""
from .flown import IngestionReport, flown_looks
from .read import read_log
from .track import CameraEvents, Track

__all__ = ["CameraEvents", "IngestionReport", "Track", "flown_looks", "read_log"]
