"""The log readers' one special error: a file cut inside a record."""
from __future__ import annotations

from ...errors import InvalidParameter


class TruncatedLog(InvalidParameter):
    """The file ends inside a record. whole_bytes: the length of the prefix that holds only
    whole records (what ``read_log(..., allow_truncated=True)`` reads instead)."""

    def __init__(self, reason: str, whole_bytes: int):
        super().__init__("log", reason)
        self.whole_bytes = int(whole_bytes)
