"""Tests of pde_search/flight/ (flight models, wind, the sortie, missions, ground-station files, upload, logs)."""
