"""Tests of pde_search/model/ (problem, camera, belief, looks, the evaluators against the oracle,
mixture, posterior, regions) and of docs/model.md."""
