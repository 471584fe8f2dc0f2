"""A request body checked as the service checks it, for callers without the web service: the CLI's
``plan --request`` / ``--caltopo``, and the CalTopo route's check of the request it builds. Errors
are (field, message) pairs, the fields named as the API's 422 names them."""
from __future__ import annotations

from typing import Any, cast


def _field(loc) -> str:
    """("body", "uav", "start") -> "uav.start"."""
    loc = [str(p) for p in loc]
    if loc and loc[0] == "body":
        loc = loc[1:]
    return ".".join(loc) or "request"


class RequestErrors(Exception):
    """The request's errors, one (field, message) pair each, as the API's 422 names them."""

    def __init__(self, errors: list[tuple[str, str]]):
        super().__init__("; ".join(f"{f}: {m}" for f, m in errors))
        self.errors = errors


def job_from_request(req, dem: str | None = None) -> object:
    """The service's own validation of a ``POST /plans`` body -> :class:`.planning.JobSpec` (no compute
    budget: that is the server's policy, PDE_COMPUTE_BUDGET), checked against the DEM ``dem`` when given
    (as the service against PDE_DEM_PATH). Raises :class:`RequestErrors` naming the fields."""
    from pydantic import TypeAdapter, ValidationError  # pydantic and the schemas only when a request is read

    from .planning import build_job
    from .request_checks import Budgets
    from .request_errors import RequestInvalid, strip_tag
    from .schemas import PlanRequest

    try:
        adapter: TypeAdapter[Any] = TypeAdapter(cast(Any, PlanRequest))  # an annotated union, not a class
        body = adapter.validate_python(req)
    except ValidationError as exc:
        raise RequestErrors([(_field(strip_tag(("body",) + tuple(e["loc"]))), e["msg"]) for e in exc.errors()]) \
            from None
    try:
        return build_job(body, Budgets(dem_path=dem or ""))
    except RequestInvalid as exc:
        raise RequestErrors([(_field(e["loc"]), e["msg"]) for e in exc.errors]) from None
