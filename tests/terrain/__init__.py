"""Tests of pde_search/terrain/ (DEMs, the clearance)."""
