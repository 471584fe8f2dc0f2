"""Tests of pde_search/search/ (a search of several sorties)."""
