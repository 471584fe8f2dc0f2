"""Planning service: a FastAPI API and a database-backed job queue run by worker processes.

``app.main.create_app`` builds the API, ``worker`` (``python -m worker``) runs the plans,
``app.serve.serve`` starts both for ``pde-search serve``. See docs/service.md.
"""
