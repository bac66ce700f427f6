r"""Neighbour search for variable smoothing lengths: a sorted cell list in numba.

Pair rule. Particles i and j interact when |r_i - r_j| < h_i + h_j, i.e. within the
support 2 h_ij of the kernel at the symmetrised length h_ij = (h_i + h_j) / 2 (the
paper, below Eq. 9). The relation is symmetric, so every neighbour row of the
result is the complete list of i's partners and each pair appears in both rows.

Cells. Space is cut into cubes of side ``cell`` (``cell_factor`` times the median
h); each particle gets the integer key ``(ix * ny + iy) * nz + iz`` of its cell.
Sorting particles by key is the spatial sort of the solver (particles close in
space are close in memory, which the pair loops need to run fast) and makes each
column of cells (fixed ix, iy) one contiguous run of keys, so finding the
particles in a range of z-cells is one binary search. Empty space costs nothing
(the dense lookup table below is only used while it is small): an expanding
debris cloud does not blow up memory.

Lookup. While the grid has at most ``DENSE_TABLE_FACTOR`` cells per particle, a
dense table (cell key -> first position in the sorted order) gives the run of
particles of any z-range of a column in O(1); a sparse cloud (far-flung ejecta)
falls back to binary search in the sorted keys.

Search. Particle i gathers the j with |r_ij| < h_i + h_j inside the sphere of
radius 2 h_i (every column of cells that the sphere touches, each z-range clipped
to the sphere). This finds every pair with h_j <= h_i. A pair with h_j > h_i and
2 h_i <= r < h_i + h_j lies outside i's sphere but inside j's: j records it while
gathering and a short serial pass adds it to i's row ("scatter extras"). The
result is exact for any distribution of h, not just for slowly varying h.

Output. A CSR structure: ``offsets`` (N + 1, int64) and ``index`` (int32), the
neighbours of i being ``index[offsets[i]:offsets[i + 1]]`` (i itself excluded).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

#: Default cell side in units of the median smoothing length.
DEFAULT_CELL_FACTOR = 1.0
#: A dense cell -> position table is used while it has at most this many cells per particle.
DENSE_TABLE_FACTOR = 16
_MAX_CELLS_PER_AXIS = 1 << 20  # keeps nx * ny * nz below 2**60


@dataclass
class Grid:
    """Cell grid: origin (3,), cell side [m] and cell counts per axis."""

    origin: np.ndarray
    cell: float
    nx: int
    ny: int
    nz: int


def make_grid(x: np.ndarray, h: np.ndarray, cell_factor: float = DEFAULT_CELL_FACTOR) -> Grid:
    """The grid covering ``x`` with cells of side ``cell_factor * median(h)``."""
    lo = x.min(axis=0)
    hi = x.max(axis=0)
    extent = float((hi - lo).max())
    cell = cell_factor * float(np.median(h))
    if not (cell > 0.0 and math.isfinite(cell)):
        raise ValueError(f"smoothing lengths must be finite and > 0 (median h = {np.median(h)!r})")
    cell = max(cell, extent / (_MAX_CELLS_PER_AXIS - 2))
    dims = np.floor((hi - lo) / cell).astype(np.int64) + 1
    return Grid(origin=lo.astype(np.float64), cell=cell, nx=int(dims[0]), ny=int(dims[1]),
                nz=int(dims[2]))


@njit(parallel=True, cache=True)
def _cell_keys(x, origin, cell, ny, nz, keys):
    inv = 1.0 / cell
    for i in prange(x.shape[0]):
        ix = np.int64((x[i, 0] - origin[0]) * inv)
        iy = np.int64((x[i, 1] - origin[1]) * inv)
        iz = np.int64((x[i, 2] - origin[2]) * inv)
        keys[i] = (ix * ny + iy) * nz + iz


def cell_keys(x: np.ndarray, grid: Grid) -> np.ndarray:
    """int64 cell key of every particle."""
    keys = np.empty(x.shape[0], dtype=np.int64)
    _cell_keys(x, grid.origin, grid.cell, grid.ny, grid.nz, keys)
    return keys


def spatial_order(x: np.ndarray, h: np.ndarray, cell_factor: float = DEFAULT_CELL_FACTOR):
    """``(order, sorted_keys, grid)``: the permutation that sorts particles by cell.

    A stable sort: particles nearly in order (the usual case between steps) cost
    about one linear pass.
    """
    grid = make_grid(x, h, cell_factor)
    keys = cell_keys(x, grid)
    order = np.argsort(keys, kind="stable")
    return order, keys[order], grid


@njit(cache=True, inline="always")
def _lower_bound(keys, value):
    lo = 0
    hi = keys.shape[0]
    while lo < hi:
        mid = (lo + hi) >> 1
        if keys[mid] < value:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(cache=True)
def _gather(i, x, h, order, keys, table, origin, cell, nx, ny, nz, out, start, cap, extra,
            estart, ecap):
    """Neighbours of i within its sphere of radius 2 h_i.

    Writes up to ``cap`` partners into ``out[start:]`` and up to ``ecap`` "extras"
    (partners j whose own sphere misses i) into ``extra[estart:]``; returns the
    total counts (which may exceed the capacities: the caller then retries).
    ``out[start + cap]`` and ``extra[estart + ecap]`` are scratch slots: the inner
    loop writes every candidate and only advances on acceptance (no branch).
    ``table`` (cell -> first sorted position, length ncells + 1) gives the runs of
    a column in O(1); an empty table falls back to binary search in ``keys``.
    """
    xi = x[i, 0]
    yi = x[i, 1]
    zi = x[i, 2]
    hi_ = h[i]
    R = 2.0 * hi_
    R2 = R * R
    inv = 1.0 / cell
    ox = origin[0]
    oy = origin[1]
    oz = origin[2]
    ix0 = max(np.int64((xi - R - ox) * inv), 0)
    ix1 = min(np.int64((xi + R - ox) * inv), nx - 1)
    iy0 = max(np.int64((yi - R - oy) * inv), 0)
    iy1 = min(np.int64((yi + R - oy) * inv), ny - 1)
    dense = table.shape[0] > 0
    last = start + cap
    elast = estart + ecap
    count = 0
    ecount = 0
    for ix in range(ix0, ix1 + 1):
        cx0 = ox + ix * cell
        dx = max(0.0, max(cx0 - xi, xi - (cx0 + cell)))
        for iy in range(iy0, iy1 + 1):
            cy0 = oy + iy * cell
            dy = max(0.0, max(cy0 - yi, yi - (cy0 + cell)))
            rest = R2 - dx * dx - dy * dy
            if rest < 0.0:
                continue
            dz = math.sqrt(rest)
            iz0 = max(np.int64((zi - dz - oz) * inv), 0)
            iz1 = min(np.int64((zi + dz - oz) * inv), nz - 1)
            if iz1 < iz0:
                continue
            base = (ix * ny + iy) * nz
            if dense:
                k0 = table[base + iz0]
                k1 = table[base + iz1 + 1]
            else:
                k0 = _lower_bound(keys, base + iz0)
                k1 = _lower_bound(keys, base + iz1 + 1)
            for k in range(k0, k1):
                p = order[k]
                rx = x[p, 0] - xi
                ry = x[p, 1] - yi
                rz = x[p, 2] - zi
                r2 = rx * rx + ry * ry + rz * rz
                hj = h[p]
                sm = hi_ + hj
                ok = (r2 < sm * sm) & (r2 < R2) & (p != i)
                out[min(start + count, last)] = p
                count += ok
                # j's own sphere misses i: i must be added to j's row
                extra[min(estart + ecount, elast)] = p
                ecount += ok & (r2 >= 4.0 * hj * hj)
    return count, ecount


@njit(parallel=True, cache=True)
def _search_padded(x, h, order, keys, table, origin, cell, nx, ny, nz, pad, counts, epad,
                   ecounts):
    """Every particle's partners into its pad row (the last column is scratch).

    Particles are visited in cell order (k -> order[k]) so that consecutive
    iterations touch the same cells.
    """
    cap = pad.shape[1] - 1
    ecap = epad.shape[1] - 1
    flat = pad.reshape(-1)
    eflat = epad.reshape(-1)
    for k in prange(x.shape[0]):
        i = order[k]
        c, e = _gather(i, x, h, order, keys, table, origin, cell, nx, ny, nz, flat,
                       i * (cap + 1), cap, eflat, i * (ecap + 1), ecap)
        counts[i] = c
        ecounts[i] = e


@njit(cache=True)
def _cell_table(keys, ncells):
    """First sorted position of every cell key (length ncells + 1)."""
    table = np.zeros(ncells + 1, dtype=np.int64)
    for k in range(keys.shape[0]):
        table[keys[k] + 1] += 1
    for c in range(ncells):
        table[c + 1] += table[c]
    return table


@njit(cache=True)
def _assemble(pad, counts, epad, ecounts, over_rows, over_offsets, over_index):
    """CSR from the padded rows, overflow rows and the scatter extras (serial extras)."""
    n = counts.shape[0]
    cap = pad.shape[1] - 1  # last column: scratch
    incoming = np.zeros(n, dtype=np.int64)
    for i in range(n):
        for k in range(ecounts[i]):
            incoming[epad[i, k]] += 1
    offsets = np.empty(n + 1, dtype=np.int64)
    offsets[0] = 0
    for i in range(n):
        offsets[i + 1] = offsets[i] + counts[i] + incoming[i]
    index = np.empty(offsets[n], dtype=np.int32)
    fill = np.empty(n, dtype=np.int64)
    over_pos = 0
    for i in range(n):
        o = offsets[i]
        c = counts[i]
        if c <= cap:
            for k in range(c):
                index[o + k] = pad[i, k]
        else:
            # rows that overflowed the pad were searched again into over_index
            while over_rows[over_pos] != i:
                over_pos += 1
            s = over_offsets[over_pos]
            for k in range(c):
                index[o + k] = over_index[s + k]
        fill[i] = o + c
    for i in range(n):
        for k in range(ecounts[i]):
            j = epad[i, k]
            index[fill[j]] = i
            fill[j] += 1
    return offsets, index


@njit(cache=True)
def _search_rows(rows, x, h, order, keys, table, origin, cell, nx, ny, nz, row_offsets, out):
    """Exact-size search of selected rows (rows ascending; out has one trailing slot)."""
    scratch = np.empty(1, dtype=np.int32)
    for r in range(rows.shape[0]):
        s = row_offsets[r]
        _gather(rows[r], x, h, order, keys, table, origin, cell, nx, ny, nz, out, s,
                row_offsets[r + 1] - s, scratch, 0, 0)


class NeighbourSearch:
    """Reusable neighbour finder; keeps its buffer capacities between calls.

    ``find(x, h, order, sorted_keys, grid)`` takes the output of :func:`spatial_order`
    and returns ``(offsets, index)`` in the particles' own order. The search reads
    particles through ``order``, so arrays need not be physically sorted; the solver
    sorts them between steps for memory locality (:meth:`sph.fragmentation.integrator.Solver`).
    """

    def __init__(self, capacity: int = 96, extra_capacity: int = 8):
        self.capacity = int(capacity)
        self.extra_capacity = int(extra_capacity)
        self._pad = None
        self._epad = None

    def _buffers(self, n):
        # one scratch column per row (see _search_padded)
        if self._pad is None or self._pad.shape != (n, self.capacity + 1):
            self._pad = np.empty((n, self.capacity + 1), dtype=np.int32)
        if self._epad is None or self._epad.shape != (n, self.extra_capacity + 1):
            self._epad = np.empty((n, self.extra_capacity + 1), dtype=np.int32)
        return self._pad, self._epad

    def find(self, x: np.ndarray, h: np.ndarray, order: np.ndarray, keys: np.ndarray, grid: Grid):
        n = x.shape[0]
        ncells = grid.nx * grid.ny * grid.nz
        if ncells <= max(DENSE_TABLE_FACTOR * n, 1 << 16):
            table = _cell_table(keys, ncells)
        else:  # a sparse cloud (e.g. far ejecta): binary search instead of a huge table
            table = np.zeros(0, dtype=np.int64)
        counts = np.empty(n, dtype=np.int64)
        ecounts = np.empty(n, dtype=np.int64)
        while True:
            pad, epad = self._buffers(n)
            _search_padded(x, h, order, keys, table, grid.origin, grid.cell, grid.nx, grid.ny, grid.nz,
                           pad, counts, epad, ecounts)
            emax = int(ecounts.max()) if n else 0
            if emax <= self.extra_capacity:
                break
            self.extra_capacity = int(1.5 * emax) + 1  # rare: a steep h gradient
        over_rows = np.flatnonzero(counts > self.capacity).astype(np.int64)
        over_offsets = np.zeros(over_rows.size + 1, dtype=np.int64)
        np.cumsum(counts[over_rows], out=over_offsets[1:])
        over_index = np.empty(over_offsets[-1] + 1, dtype=np.int32)
        if over_rows.size:
            _search_rows(over_rows, x, h, order, keys, table, grid.origin, grid.cell, grid.nx, grid.ny,
                         grid.nz, over_offsets, over_index)
        offsets, index = _assemble(pad, counts, epad, ecounts, over_rows, over_offsets, over_index)
        # grow the pad for next time if many rows overflowed (a few outliers stay on the slow path)
        if over_rows.size > max(16, n // 1000):
            self.capacity = int(np.percentile(counts, 99.9)) + 16
        return offsets, index


def find_neighbours(x: np.ndarray, h: np.ndarray, cell_factor: float = DEFAULT_CELL_FACTOR,
                    capacity: int = 96, extra_capacity: int = 8):
    """Neighbours ``(offsets, index)`` of particles in any order (one-off search)."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    h = np.ascontiguousarray(h, dtype=np.float64)
    order, keys, grid = spatial_order(x, h, cell_factor)
    return NeighbourSearch(capacity, extra_capacity).find(x, h, order, keys, grid)
