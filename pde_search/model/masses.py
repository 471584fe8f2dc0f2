"""The belief's cell masses as the evaluators' kernels read them: separable or a full grid.

A Gaussian belief is separable (:mod:`pde_search.model.belief`): the kernels get ``mass_x``
(nx,), its prefix sums ``cum_x`` (nx + 1,) and ``mass_y`` (ny,), and a run [a, b) of row j
holds ``mass_y[j] (cum_x[b] - cum_x[a])``. A prior of regions (:mod:`pde_search.model.prior`)
is not: its kernels get the (ny, nx) mass grid as ``mass_x``, the per-row prefix sums
``cum[j, i] = sum_{i' < i} mass[j, i']`` (ny, nx + 1) as ``cum_x`` and ones as ``mass_y``,
and the same run holds ``1 * (cum[j, b] - cum[j, a])``.

The helpers below read either form; numba picks the reading when it compiles a kernel for
the arrays' dimensions (:func:`numba.extending.overload`), so the separable kernels are the
same arithmetic as before, float for float, and the grid's are a compilation of their own.
"""
from __future__ import annotations

from numba.extending import overload


def n_cols(mass):
    """nx: the columns of a belief's masses (1-D: its length; 2-D: its second dimension)."""
    return mass.shape[0] if mass.ndim == 1 else mass.shape[1]


def cum_at(cum, j, col):
    """C(col) on row j: ``cum[col]`` (separable) or ``cum[j, col]`` (a grid)."""
    return cum[col] if cum.ndim == 1 else cum[j, col]


def cell_mass(mass, j, i):
    """The mass of column i (separable, without its row's factor) or of cell (i, j) (a grid)."""
    return mass[i] if mass.ndim == 1 else mass[j, i]


@overload(n_cols)
def _n_cols(mass):
    if mass.ndim == 1:
        return lambda mass: mass.shape[0]
    return lambda mass: mass.shape[1]


@overload(cum_at)
def _cum_at(cum, j, col):
    if cum.ndim == 1:
        return lambda cum, j, col: cum[col]
    return lambda cum, j, col: cum[j, col]


@overload(cell_mass)
def _cell_mass(mass, j, i):
    if mass.ndim == 1:
        return lambda mass, j, i: mass[i]
    return lambda mass, j, i: mass[j, i]
