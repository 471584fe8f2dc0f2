"""One entry point for every flight log format: :func:`read_log`."""
from __future__ import annotations

import dataclasses
import hashlib
import os

from ...errors import InvalidParameter
from .dataflash import looks_like_dataflash, read_dataflash
from .errors import TruncatedLog
from .gpx import looks_like_gpx, read_gpx
from .tlog import looks_like_tlog, read_tlog
from .track import Track
from .ulog import looks_like_ulog, read_ulog

#: format name -> (content test, reader, file extensions)
FORMATS = {
    "ulog": (looks_like_ulog, read_ulog, (".ulg",)),
    "dataflash": (looks_like_dataflash, read_dataflash, (".bin",)),
    "gpx": (looks_like_gpx, read_gpx, (".gpx",)),
    "tlog": (looks_like_tlog, read_tlog, (".tlog",)),
}


def read_log(source, filename: str | None = None, *, allow_truncated: bool = False) -> Track:
    """Read a flight log into a :class:`Track`.

    source: the file's bytes, or a path. filename: the file's name (for its extension;
    defaults to the path's). The format is recognised by content (ULog magic, a DataFlash
    FMT record, GPX XML, a tlog's timestamp + MAVLink start byte); the extension only
    names the format in the error when the content is not recognised. Raises
    ``InvalidParameter("log", reason)`` for an empty, unrecognised, corrupt or truncated
    file, and for one without positions or without UTC time; never a parser's exception.
    allow_truncated: read a file that ends inside a record (a log cut by a power loss)
    up to its last whole record, and say so in ``Track.notes``; the hash stays the
    whole file's. A GPX file cut short is refused all the same (its XML is broken).
    """
    if isinstance(source, (bytes, bytearray, memoryview)):
        data = bytes(source)
    elif isinstance(source, (str, os.PathLike)):
        filename = filename or os.path.basename(os.fspath(source))
        try:
            with open(source, "rb") as f:
                data = f.read()
        except OSError as exc:
            raise InvalidParameter("log", f"cannot be read: {exc.strerror or exc}") from None
    else:
        raise InvalidParameter("log", f"must be a file's bytes or a path, got {type(source).__name__}")
    if not data:
        raise InvalidParameter("log", "is empty (0 bytes)")
    sha256 = hashlib.sha256(data).hexdigest()
    for name, (looks_like, reader, _ext) in FORMATS.items():
        if looks_like(data):
            try:
                return _read(name, reader, data, sha256)
            except TruncatedLog as cut:
                if not allow_truncated:
                    raise InvalidParameter("log", f"{cut.reason} (allow_truncated reads the whole records before "
                                                  "the cut)") from None
                track = _read(name, reader, data[:cut.whole_bytes], sha256)
                return dataclasses.replace(track, notes=track.notes + (
                    f"truncated: read the first {cut.whole_bytes} of {len(data)} bytes (the whole records); "
                    f"{cut.reason}",))
    return _unrecognised(filename)


def _read(name: str, reader, data: bytes, sha256: str) -> Track:
    if not data:
        raise InvalidParameter("log", f"{name} file is cut before its first whole record")
    try:
        return reader(data, sha256)
    except InvalidParameter:
        raise
    except Exception as exc:  # a parser's own failure on damaged input is still the file's fault
        raise InvalidParameter("log", f"{name} file could not be parsed ({type(exc).__name__}: {exc})") from None


def _unrecognised(filename: str | None):
    ext = os.path.splitext(filename or "")[1].lower()
    expected = next((n for n, (_l, _r, exts) in FORMATS.items() if ext in exts), None)
    if expected:
        raise InvalidParameter("log", f"is named {ext} but its content is not a {expected} file (corrupt, or another "
                                      "format)")
    raise InvalidParameter("log", "is not a recognised flight log: expected a MAVLink .tlog, an ArduPilot DataFlash "
                                  ".bin, a PX4 .ulg or a GPX track")
