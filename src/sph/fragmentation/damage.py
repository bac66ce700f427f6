r"""Grady-Kipp fragmentation with a Weibull flaw distribution (Benz & Asphaug 1994, 1995).

Flaws (Benz & Asphaug 1994, Icarus 107, 98, Sec. 3.3; 1995, CPC 87, 253, Sec. 3). The
number of flaws per unit volume with activation strain below eps is the Weibull law
n(eps) = k eps^m. For a body of volume V the j-th weakest flaw (j = 1, 2, ...) activates
at eps_j = (j / (k V))^(1/m); flaws are handed out to uniformly random particles, in order
of j, until every particle holds at least one (coupon collector: N H_N flaws on average,
H_N the N-th harmonic number, about N ln N). :func:`sample_flaws` does this and stores
the thresholds of each particle, ascending, in CSR form.

Activation. A flaw is active while the local tensile strain exceeds its threshold;
the strain is eps = sigma_1 / ((1 - D) E), sigma_1 the largest principal value of the
(damaged) total stress and E Young's modulus (:func:`max_tensile_strain`; 0 in
compression). :func:`active_flaws` counts the active flaws by binary search.

Growth. Grady & Kipp (1980): a crack growing at c_g from one flaw has, after t, damaged
the fraction D = (c_g t / R_s)^3 of a volume of radius R_s; n_a independent cracks damage
n_a times that, so (Benz & Asphaug 1995, Eq. for dD^{1/3}/dt)::

    d D^(1/3) / dt = n_a^(1/3) c_g / R_s        (default, RATE_CBRT_N)

The damage is evolved as D^(1/3), whose rate is bounded. Field codes differ; the
alternatives are switches (the ``mode`` bit field of :func:`damage_rate`):

(a) scaling with the number of active flaws: ``RATE_CBRT_N`` n_a^(1/3) (Benz & Asphaug
    1995; also OpenSPH), ``RATE_INDEPENDENT`` c_g/R_s for any n_a >= 1 (the single-crack
    Grady & Kipp form of Benz & Asphaug 1994), ``RATE_LINEAR_N`` n_a c_g/R_s
    (miluphcuda's damage.cu).
(b) ``CAP_ACTIVATED_FRACTION`` (default on): D <= n_a / n_tot, a particle cannot be
    more damaged than the fraction of its flaws that have been activated (Benz & Asphaug
    1994, 1995; enforced by SPH5, miluphcuda and Spheral; OpenSPH omits it). Pass the
    largest n_a ever reached to :func:`limit_cbrt_damage` (activation is irreversible).
(c) which sound speed c_g = 0.4 c multiplies, :func:`crack_speed`: ``CG_LONGITUDINAL``
    (default) 0.4 sqrt((A + 4 mu/3) / rho0), the longitudinal speed of intact material
    (Benz & Asphaug 1994, after Lawn & Wilshaw 1975: terminal crack speed ~0.4 c_l;
    OpenSPH); ``CG_LONGITUDINAL_LOCAL`` 0.4 sqrt((A + 4 mu (1 - D)/3) / rho) at the local
    density and damaged shear modulus (miluphcuda); ``CG_EOS`` 0.4 times the particle's
    EOS sound speed.
(d) ``FLOOR_APPENDIX_C``: keep 1 - D >= floor (default floor 1e-12, Sevecek et al. 2017,
    Appendix C), so fully damaged material keeps a trace of its stress and damps the
    sub-resolution acoustic waves. Off by default (the paper's main runs use D <= 1).

R_s is the radius of the volume a particle represents, R_s = (3 m / (4 pi rho))^(1/3)
(:func:`damage_radius`), the radius of Grady & Kipp's volume. miluphcuda uses h, OpenSPH
2h (its kernel radius); any of them can be passed. The solver's default is 2h
(``Numerics.damage_radius``): with the volume radius damage grows 3.9x faster and the
benchmark scene's ejecta do not form fragments (docs/fragments.md).

D never exceeds 1, never decreases, and does not grow without tension (eps <= 0 or no
active flaw).
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np
from numba import njit

from sph.fragmentation.materials import C_LONG, MU, RHO0, TIL_A

# --- mode bit field of damage_rate / damage_max / limit_cbrt_damage -------------------
RATE_CBRT_N = 0
RATE_INDEPENDENT = 1
RATE_LINEAR_N = 2
RATE_MASK = 3
CAP_ACTIVATED_FRACTION = 4
FLOOR_APPENDIX_C = 8
#: Benz & Asphaug (1995) rate with the activated-fraction cap of Benz & Asphaug (1994).
DEFAULT_MODE = RATE_CBRT_N | CAP_ACTIVATED_FRACTION
#: Appendix C of Sevecek et al. (2017): (1 - D) >= 1e-12.
APPENDIX_C_FLOOR = 1e-12

# --- which sound speed the crack speed is a fraction of --------------------------------
CG_LONGITUDINAL = 0
CG_LONGITUDINAL_LOCAL = 1
CG_EOS = 2
#: c_g = 0.4 c (Benz & Asphaug 1994, after Lawn & Wilshaw 1975).
CRACK_SPEED_FRACTION = 0.4


# ======================================================================== flaws
@dataclass(frozen=True)
class Flaws:
    """Activation thresholds of the flaws of N particles in CSR form.

    ``thresholds[offsets[i]:offsets[i+1]]`` are the activation strains of particle i,
    ascending; ``count[i] = offsets[i+1] - offsets[i] >= 1``. ``volume``, ``k``, ``m``
    record the Weibull parameters they were drawn with.
    """

    offsets: np.ndarray     # (N + 1,) int64
    thresholds: np.ndarray  # (total,) float64
    count: np.ndarray       # (N,) int64
    volume: float
    k: float
    m: float

    @property
    def n_particles(self) -> int:
        return int(self.count.shape[0])

    @property
    def total(self) -> int:
        """Total number of flaws."""
        return int(self.thresholds.shape[0])

    def of(self, i: int) -> np.ndarray:
        """Thresholds of particle i (a view)."""
        return self.thresholds[self.offsets[i]:self.offsets[i + 1]]

    @property
    def weakest(self) -> np.ndarray:
        """The lowest activation strain of every particle, (N,)."""
        return self.thresholds[self.offsets[:-1]]


@njit(cache=True)
def _cover(draws, seen, n_seen):
    """Mark particles hit by ``draws`` until all are seen; return (draws used, n_seen)."""
    n = seen.shape[0]
    for j in range(draws.shape[0]):
        p = draws[j]
        if not seen[p]:
            seen[p] = True
            n_seen += 1
            if n_seen == n:
                return j + 1, n_seen
    return draws.shape[0], n_seen


@njit(cache=True)
def _to_csr(owner, n, scale, inv_m):
    """Counting sort of flaws j = 1..J (owner[j-1]) into CSR with eps_j = scale j^(1/m)."""
    total = owner.shape[0]
    count = np.zeros(n, dtype=np.int64)
    for j in range(total):
        count[owner[j]] += 1
    offsets = np.empty(n + 1, dtype=np.int64)
    offsets[0] = 0
    for i in range(n):
        offsets[i + 1] = offsets[i] + count[i]
    fill = offsets[:-1].copy()
    thresholds = np.empty(total, dtype=np.float64)
    for j in range(total):
        p = owner[j]
        # j increases, so thresholds come out ascending within each particle
        thresholds[fill[p]] = scale * (j + 1.0) ** inv_m
        fill[p] += 1
    return offsets, thresholds, count


def _harmonic(n: int) -> float:
    if n < 100:
        return float(np.sum(1.0 / np.arange(1, n + 1)))
    return math.log(n) + 0.5772156649015329 + 1.0 / (2 * n) - 1.0 / (12 * n * n)


def sample_flaws(n_particles, volume, k, m, rng=None) -> Flaws:
    r"""Weibull flaws for N particles of a body of total volume V (Benz & Asphaug 1994).

    Flaw j = 1, 2, ... gets the activation strain eps_j = (j / (k V))^(1/m) and goes to a
    uniformly random particle, until every particle holds at least one flaw.

    Parameters: ``n_particles`` N >= 1; ``volume`` V [m^3] of the whole body;
    ``k`` [m^-3] and ``m`` [1] the Weibull parameters (Table 1: 4e35 m^-3, 9); ``rng``
    a :class:`numpy.random.Generator`, a seed, or None. Quantities are accepted for V and k.
    """
    from fits.units import positive

    if isinstance(n_particles, bool) or not isinstance(n_particles, (int, np.integer)) \
            or not 1 <= n_particles < 2**31 - 1:
        raise ValueError(f"n_particles must be an integer in [1, 2^31 - 1), got {n_particles!r}")
    n = int(n_particles)
    volume = float(positive(volume, "m3", "volume"))
    k = float(positive(k, "m-3", "k (Weibull coefficient)"))
    m = float(positive(m, "", "m (Weibull exponent)"))
    if not isinstance(rng, np.random.Generator):
        rng = np.random.default_rng(rng)

    seen = np.zeros(n, dtype=np.bool_)
    n_seen = 0
    chunks = []
    size = int(n * (_harmonic(n) + 2.0)) + 16   # mean N H_N, s.d. about 1.3 N
    while n_seen < n:
        draws = rng.integers(0, n, size=size, dtype=np.int32)
        used, n_seen = _cover(draws, seen, n_seen)
        chunks.append(draws[:used])
        size = n + 16
    owner = chunks[0] if len(chunks) == 1 else np.concatenate(chunks)
    # (k V)^(-1/m) as a product of two powers: k V overflows for large bodies in cgs-like k
    scale = k ** (-1.0 / m) * volume ** (-1.0 / m)
    offsets, thresholds, count = _to_csr(owner, n, scale, 1.0 / m)
    return Flaws(offsets=offsets, thresholds=thresholds, count=count, volume=volume, k=k, m=m)


# ======================================================================== kernels
@njit(cache=True, fastmath=False)
def active_flaws(eps, offsets, thresholds, i):
    """Number of flaws of particle i with activation threshold strictly below ``eps``."""
    lo = offsets[i]
    hi = offsets[i + 1]
    while lo < hi:  # first index with thresholds[idx] >= eps
        mid = (lo + hi) >> 1
        if thresholds[mid] < eps:
            lo = mid + 1
        else:
            hi = mid
    return lo - offsets[i]


@njit(cache=True, fastmath=False)
def max_principal(s_xx, s_yy, s_zz, s_xy, s_xz, s_yz):
    """Largest eigenvalue of a symmetric 3x3 tensor, closed form (Smith 1961, trigonometric)."""
    p1 = s_xy * s_xy + s_xz * s_xz + s_yz * s_yz
    q = (s_xx + s_yy + s_zz) / 3.0
    a = s_xx - q
    b = s_yy - q
    c = s_zz - q
    p2 = a * a + b * b + c * c + 2.0 * p1
    if p2 <= 0.0:
        return q
    p = math.sqrt(p2 / 6.0)
    # r = det(B) / 2 with B = (S - q 1) / p, formed from the scaled entries so that p^3 cannot
    # underflow (stresses of ~1e-110 Pa would otherwise divide by zero)
    a, b, c = a / p, b / p, c / p
    xy, xz, yz = s_xy / p, s_xz / p, s_yz / p
    r = 0.5 * (a * (b * c - yz * yz) - xy * (xy * c - yz * xz) + xz * (xy * yz - b * xz))
    if r <= -1.0:
        phi = math.pi / 3.0
    elif r >= 1.0:
        phi = 0.0
    else:
        phi = math.acos(r) / 3.0
    return q + 2.0 * p * math.cos(phi)


@njit(cache=True, fastmath=False)
def max_tensile_strain(sigma6, young_modulus, damage):
    r"""Local tensile strain eps = sigma_1 / ((1 - D) E), 0 if sigma_1 <= 0 (compression).

    ``sigma6``: the total stress in the [xx, yy, zz, xy, xz, yz] layout (a row view of an
    (N, 6) array or a 6-tuple), as carried by the damaged material, i.e. the output of
    :func:`sph.fragmentation.rheology.damaged_stress`; dividing by the damaged modulus (1 - D) E then
    recovers the strain of the material (Benz & Asphaug 1994, Sec. 3.3). (1 - D) is
    floored at 1e-20 so D = 1 gives a finite value.
    """
    s1 = max_principal(sigma6[0], sigma6[1], sigma6[2], sigma6[3], sigma6[4], sigma6[5])
    if not (s1 > 0.0):
        return 0.0
    intact = 1.0 - damage
    if intact < 1e-20:
        intact = 1e-20
    return s1 / (intact * young_modulus)


@njit(cache=True, fastmath=False)
def damage_max(n_act, n_flaws, mode, floor=APPENDIX_C_FLOOR):
    """Upper bound of D: 1, n_act/n_flaws with CAP_ACTIVATED_FRACTION, 1 - floor with FLOOR_APPENDIX_C."""
    d = 1.0
    if (mode & CAP_ACTIVATED_FRACTION) != 0 and n_flaws > 0:
        frac = n_act / n_flaws
        if frac < d:
            d = frac
    if (mode & FLOOR_APPENDIX_C) != 0:
        top = 1.0 - floor
        if top < d:
            d = top
    if d < 0.0:
        d = 0.0
    return d


@njit(cache=True, fastmath=False)
def damage_rate(cbrt_D, n_act, n_flaws, eps, R_s, c_g, mode, floor=APPENDIX_C_FLOOR):
    r"""d(D^(1/3))/dt of one particle (module docstring; mode = bit field, DEFAULT_MODE).

    ``cbrt_D`` current D^(1/3); ``n_act`` active flaws now (:func:`active_flaws`);
    ``n_flaws`` the particle's flaws; ``eps`` its tensile strain; ``R_s`` [m] and
    ``c_g`` [m/s] (:func:`damage_radius`, :func:`crack_speed`). Zero without tension or
    active flaws and once D has reached :func:`damage_max`::

        RATE_CBRT_N:      n_act^(1/3) c_g / R_s
        RATE_INDEPENDENT: c_g / R_s
        RATE_LINEAR_N:    n_act c_g / R_s
    """
    if n_act <= 0 or not (eps > 0.0):
        return 0.0
    d_top = damage_max(n_act, n_flaws, mode, floor)
    if cbrt_D * cbrt_D * cbrt_D >= d_top:
        return 0.0
    rate = c_g / R_s
    law = mode & RATE_MASK
    if law == RATE_CBRT_N:
        rate *= n_act ** (1.0 / 3.0)
    elif law == RATE_LINEAR_N:
        rate *= n_act
    return rate


@njit(cache=True, fastmath=False)
def limit_cbrt_damage(cbrt_D, n_act_max, n_flaws, mode, floor=APPENDIX_C_FLOOR):
    """Clip an integrated D^(1/3) to [0, damage_max^(1/3)] (call after every update).

    ``n_act_max`` is the largest number of flaws ever active in the particle, so the cap
    never lowers an already reached damage. A NaN passes through unchanged, so that the
    integrator's finite check reports the particle instead of a clip hiding it.
    """
    top = damage_max(n_act_max, n_flaws, mode, floor) ** (1.0 / 3.0)
    if cbrt_D > top:
        return top
    if cbrt_D < 0.0:
        return 0.0
    return cbrt_D


@njit(cache=True, fastmath=False)
def crack_speed(mat, rho, cs, D, which):
    """c_g = 0.4 c with c chosen by ``which`` (CG_LONGITUDINAL default, see module docstring).

    ``mat`` = Material.as_array(); ``rho`` local density; ``cs`` the EOS sound speed
    (used by CG_EOS only); ``D`` damage (used by CG_LONGITUDINAL_LOCAL only).
    """
    if which == CG_LONGITUDINAL_LOCAL:
        dd = D if D < 1.0 else 1.0
        if dd < 0.0:
            dd = 0.0
        r = rho if rho > 0.0 else mat[RHO0]
        c = math.sqrt((mat[TIL_A] + 4.0 * mat[MU] * (1.0 - dd) / 3.0) / r)
    elif which == CG_EOS:
        c = cs
    else:
        c = mat[C_LONG]
    return CRACK_SPEED_FRACTION * c


@njit(cache=True, fastmath=False)
def damage_radius(mass, rho):
    """R_s = (3 m / (4 pi rho))^(1/3), the radius of the volume a particle represents (rho > 0)."""
    return (3.0 * mass / (4.0 * math.pi * rho)) ** (1.0 / 3.0)


def damage_radius_factor(value) -> float:
    """R_s / h of ``numerics.damage_radius`` ("h" -> 1, "2h" -> 2, "2.9h" -> 2.9), 0 for "volume"."""
    if value == "volume":
        return 0.0
    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]*(?:[eE][-+]?[0-9]+)?)\s*h\s*", str(value))
    try:
        f = float(m.group(1) or 1.0) if m else -1.0
    except ValueError:                       # a bare "." or exponent, e.g. ".h", "e5h"
        f = -1.0
    if not 0.0 < f <= 100.0:
        raise ValueError(f"numerics.damage_radius must be 'volume' or '<f>h' with f in (0, 100] "
                         f"(e.g. 'h', '2h', '2.9h'); got {value!r}")
    return f
