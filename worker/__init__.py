"""Worker processes that run queued plans (``python -m worker``, console script ``pde-search-worker``)."""
