"""Tests of pde_search/optimizers/ (PDE, its rivals, the patterns, flyable_pde)."""
