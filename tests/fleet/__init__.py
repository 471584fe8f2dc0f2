"""Tests of pde_search/fleet/."""
