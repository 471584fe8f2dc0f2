"""The one error type of the planner core: a parameter outside its valid range."""
from __future__ import annotations


class InvalidParameter(ValueError):
    """A physical parameter is outside its valid range.

    ``field`` names the parameter (as it appears in the problem dictionary),
    so that a caller (CLI, API) can tell the user which input is wrong.
    """

    def __init__(self, field: str, message: str):
        super().__init__(f"{field}: {message}")
        self.field = field
        self.reason = message
