"""API routers; app.main includes each (and app.routes.mission when it exists)."""
