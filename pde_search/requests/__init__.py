"""The request layer: what a search request may say and how it becomes a core job.

The request schemas (pydantic: :mod:`.schemas`, :mod:`.fleet_schemas`, :mod:`.search_schemas`)
and their translation into the core's problem, frame and job spec (:mod:`.planning`,
:mod:`.fleet_planning`, :mod:`.search_planning`), with the 422 entries naming the request field
(:mod:`.request_errors`) and the service's limits (:mod:`.request_checks`). The web service
(``app/``) and ``pde-search plan`` both import it; it imports neither FastAPI nor SQLAlchemy
(tests/test_cli_imports.py), so a CLI plan does not pay for the web stack.
"""
