"""Readers for the input files of the Boulder collisional code (Morbidelli et al. 2009;
M. Broz's version, github.com/miroslavbroz/boulder), returning SI values.

Formats (Fortran free format, ``d`` exponents allowed; ``/*`` lines are comments):

* ``ib.data`` - initial bins: number of populations; per population a header ``a, da, nbins,
  m_trash [g], 0`` then per bin a line ``m [g], r [cm], M_bin [g]`` and a line ``e, i``.
* ``sfd*.dat_EDITED`` - the same SFD before binning: ``nbins, rho [g/cm^3], r_min [km], ...``
  then ``index, r [km], N``.
* ``collprob.dat`` - for impactor i, target j (i outer loop): ``P_i [km^-2 yr^-1], v [km/s]``.
* ``phys_par.dat`` - per population ``rho Q0 a B b rho_Q divisor`` (cgs; see fits.QDStarLaw).
* ``param.dat`` - ``dtcol dtmax t0 tend dtout`` [yr].
* ``yarko.dat`` - one tau-table file name per population; ``yarko_dadt_*.out`` - ``D [km] tau [Myr]``.
* ``pop_decay.dat`` - ``t [yr]`` then one decay factor per population.
* ``transport.dat`` - Nanuli^2 fractions (i -> j, i outer) of dynamically removed bodies that
  move to another population.
* ``boulder.in`` - file names, seed, options; ``gen_ic.in`` - the initial-condition generator's input.
* ``ob.data`` (output) - per output time and population a header ``t [yr], population, nbins``
  then per bin ``m [g], r [cm], M_bin [g]``.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from breakups.inputs import read_text

YEAR = 365.25 * 86400.0          #: Julian year [s] (the Boulder code's YEAR = 31557600 s)
KM = 1e3


def _numbers(text: str) -> list[float]:
    out = []
    for tok in text.replace(",", " ").split():
        try:
            out.append(float(tok.replace("d", "e").replace("D", "E")))
        except ValueError:
            break  # a trailing label ("MB vs MB", "annulus 1 -> 1")
    return out


def _data_lines(path) -> list[tuple[int, list[float]]]:
    """(line number, numbers) of every non-comment line that starts with a number."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"Boulder input file not found: {path}")
    rows = []
    for lineno, line in enumerate(read_text(path, "a Boulder input table").splitlines(), 1):
        text = line.strip()
        if not text or text.startswith(("/*", "#", "!")):
            continue
        nums = _numbers(text)
        if nums:
            rows.append((lineno, nums))
    return rows


@dataclass(frozen=True)
class BoulderBins:
    """One population of ``ib.data``: per-bin body mass [kg], radius [m], total mass [kg]."""

    a: float
    da: float
    body_mass: np.ndarray
    radius: np.ndarray
    bin_mass: np.ndarray
    trash_mass: float

    @property
    def diameter(self) -> np.ndarray:
        return 2.0 * self.radius

    @property
    def number(self) -> np.ndarray:
        """Bodies per bin, M_bin / m (rounded: the file stores whole bodies)."""
        n = self.bin_mass / self.body_mass
        return np.where(n < 1e4, np.round(n), n)

    @property
    def density(self) -> float:
        """Bulk density [kg m^-3] implied by the bins' masses and radii."""
        return float(np.median(self.body_mass / (4.0 / 3.0 * np.pi * self.radius**3)))

    @property
    def mass_ratio(self) -> float:
        return float(np.median(self.body_mass[1:] / self.body_mass[:-1]))


def read_ib(path) -> list[BoulderBins]:
    """Read ``ib.data`` (initial bins of every population)."""
    rows = _data_lines(path)
    if not rows:
        raise ValueError(f"{path}: empty ib.data")
    npop = int(rows[0][1][0])
    pops, i = [], 1
    for p in range(npop):
        try:
            lineno, head = rows[i]
            a, da, nb, trash = head[0], head[1], int(head[2]), head[3]
        except (IndexError, ValueError) as exc:
            raise ValueError(f"{path}: population {p + 1}: expected a header 'a da nbins m_trash 0'") from exc
        i += 1
        body, rad, tot = [], [], []
        for b in range(nb):
            try:
                lineno, vals = rows[i]
                m, r, M = vals[:3]
            except (IndexError, ValueError) as exc:
                raise ValueError(f"{path}: population {p + 1}, bin {b + 1}: expected 'm r M_bin'") from exc
            body.append(m), rad.append(r), tot.append(M)
            i += 2  # skip the 'e i' line
        pops.append(BoulderBins(a, da, np.array(body) * 1e-3, np.array(rad) * 1e-2,
                                np.array(tot) * 1e-3, trash * 1e-3))
    return pops


@dataclass(frozen=True)
class BoulderOutput:
    """``ob.data``: output times [yr] and, per time, one :class:`BoulderBins` per population
    (``a``, ``da`` and ``trash_mass`` are not in the file: 0)."""

    times: np.ndarray
    bins: list

    def cumulative_at(self, population: int, time_yr: float, diameters) -> np.ndarray:
        """N(>=D) of ``population`` (0-based) at the output nearest ``time_yr``, at ``diameters``
        [m]: the estimator of :meth:`collisional.io.Run.cumulative_at` (log-log between the lower
        edges of the occupied bins), with lower edges at the geometric means of neighbouring
        bins' diameters in that output (the Boulder code renumbers its bins as the smallest ones
        come and go, and a bin's radius is that of its mean body)."""
        i = int(np.argmin(np.abs(self.times - time_yr)))
        b = self.bins[i][population]
        n = b.bin_mass / b.body_mass
        d = b.diameter
        edges = np.concatenate(([d[0] * np.sqrt(d[0] / d[1])], np.sqrt(d[1:] * d[:-1])))
        cum = np.cumsum(n[::-1])[::-1]
        occ = np.flatnonzero(n > 0)
        D = np.atleast_1d(np.asarray(diameters, dtype=float))
        if occ.size == 0:
            return np.zeros(D.shape)
        d, N = edges[: occ[-1] + 1], cum[: occ[-1] + 1]
        ok = N > 0
        out = np.exp(np.interp(np.log(D), np.log(d[ok]), np.log(N[ok]), right=-np.inf))
        out[D < d[0]] = N[0]
        return out


def read_ob(path) -> BoulderOutput:
    """Read a Boulder output ``ob.data`` (SFDs of every population at every output time)."""
    rows = _data_lines(path)
    times, snaps, i = [], [], 0
    while i < len(rows):
        lineno, head = rows[i]
        if len(head) != 3:
            raise ValueError(f"{path}:{lineno}: expected a header 't population nbins'")
        t, pop, nb = head[0], int(head[1]), int(head[2])
        vals = np.array([r[1][:3] for r in rows[i + 1: i + 1 + nb]], dtype=float).reshape(-1, 3)
        if vals.shape[0] != nb:
            raise ValueError(f"{path}:{lineno}: population {pop} at t = {t:g} yr has {vals.shape[0]} of {nb} bins")
        i += 1 + nb
        if pop == 1:
            times.append(t), snaps.append([])
        if not snaps or pop != len(snaps[-1]) + 1:
            raise ValueError(f"{path}:{lineno}: populations out of order (population {pop})")
        snaps[-1].append(BoulderBins(0.0, 0.0, vals[:, 0] * 1e-3, vals[:, 1] * 1e-2, vals[:, 2] * 1e-3, 0.0))
    if not times:
        raise ValueError(f"{path}: empty ob.data")
    return BoulderOutput(np.array(times), snaps)


@dataclass(frozen=True)
class BoulderSFD:
    """``sfd*.dat_EDITED``: per-bin radius [m] and number of bodies, bulk density [kg m^-3]."""

    radius: np.ndarray
    number: np.ndarray
    density: float

    @property
    def diameter(self) -> np.ndarray:
        return 2.0 * self.radius


def read_sfd_edited(path) -> BoulderSFD:
    rows = _data_lines(path)
    if not rows:
        raise ValueError(f"{path}: empty SFD file")
    head = rows[0][1]
    nb, rho = int(head[0]), head[1]
    body = [r for _, r in rows[1:]]
    if len(body) != nb:
        raise ValueError(f"{path}: header announces {nb} bins, the file has {len(body)} rows")
    try:
        radius = np.array([r[1] for r in body]) * KM
        number = np.array([r[2] for r in body])
    except IndexError as exc:
        raise ValueError(f"{path}: expected rows 'index r[km] N'") from exc
    return BoulderSFD(radius, number, rho * 1e3)


@dataclass(frozen=True)
class CollisionMatrix:
    """Intrinsic collision probabilities ``p_i[i, j]`` [m^-2 s^-1] and mean impact speeds
    ``v_imp[i, j]`` [m/s] of projectiles of population i on targets of population j."""

    p_i: np.ndarray
    v_imp: np.ndarray


def read_collprob(path, n_populations: int | None = None) -> CollisionMatrix:
    rows = [r for _, r in _data_lines(path)]
    n = int(round(np.sqrt(len(rows)))) if n_populations is None else int(n_populations)
    if n < 1 or len(rows) < n * n:
        raise ValueError(f"{path}: expected {n}x{n} = {n * n} lines 'P_i v', found {len(rows)}")
    vals = np.array([r[:2] for r in rows[: n * n]], dtype=float).reshape(n, n, 2)
    return CollisionMatrix(vals[:, :, 0] / KM**2 / YEAR, vals[:, :, 1] * KM)


@dataclass(frozen=True)
class PhysPar:
    """One population of ``phys_par.dat``: bulk density [kg m^-3] and its Q*_D law."""

    density: float
    qstar: object  # fits.QDStarLaw


def read_phys_par(path) -> list[PhysPar]:
    """Bulk densities and Q*_D laws (via :func:`fits.read_boulder_phys_par`)."""
    from fits import read_boulder_phys_par

    laws = read_boulder_phys_par(path)
    rows = [r for _, r in _data_lines(path)]
    return [PhysPar(float(r[0]) * 1e3, law) for r, law in zip(rows, laws)]


@dataclass(frozen=True)
class TimeParameters:
    """``param.dat`` in seconds: initial step, maximum step, start, end, output interval."""

    dt_initial: float
    dt_max: float
    t_start: float
    t_end: float
    dt_output: float


def read_param(path) -> TimeParameters:
    rows = [r for _, r in _data_lines(path)]
    if not rows or len(rows[0]) < 5:
        raise ValueError(f"{path}: expected 'dtcol dtmax t0 tend dtout' [yr]")
    dtcol, dtmax, t0, tend, dtout = (v * YEAR for v in rows[0][:5])
    return TimeParameters(dtcol, dtmax, t0, tend, dtout)


#: Interpolations of a decay table: "log", log tau linear in log D between rows (the Boulder
#: code's ``loginterp`` in ``yarko_decay.f`` since 6162461; linear in a segment that starts at
#: D = 0), or "linear", tau linear in D (its ``linterp`` before).
DECAY_INTERPOLATIONS = ("log", "linear")


@dataclass(frozen=True)
class DecayTable:
    """Dynamical decay time tau(D): diameters [m] (increasing), tau [s], and how to interpolate
    between rows (one of :data:`DECAY_INTERPOLATIONS`)."""

    diameter: np.ndarray
    tau: np.ndarray
    source: str = ""
    interpolation: str = "log"

    def __post_init__(self):
        if self.interpolation not in DECAY_INTERPOLATIONS:
            raise ValueError(f"decay interpolation must be one of {DECAY_INTERPOLATIONS}, got {self.interpolation!r}")

    def __call__(self, D, *, extrapolate: bool = False):
        """tau [s] at D [m]; outside the table an error, or with ``extrapolate`` the end values."""
        D = np.asarray(D, dtype=np.float64)
        d, tau = self.diameter, self.tau
        lo, hi = d[0], d[-1]
        if not extrapolate and np.any((D < lo) | (D > hi)):
            bad = D[(D < lo) | (D > hi)]
            raise ValueError(f"decay table {self.source or ''} covers D = {lo:g}-{hi:g} m; "
                             f"asked for D = {bad.min():g}-{bad.max():g} m (set extrapolate = true to "
                             "hold the end values)")
        if self.interpolation == "linear":
            return np.interp(D, d, tau)
        x = np.clip(D, lo, hi)
        i = np.clip(np.searchsorted(d, x, side="left"), 1, d.size - 1)
        x0, x1, y0, y1 = d[i - 1], d[i], tau[i - 1], tau[i]
        lin = y0 + (y1 - y0) * (x - x0) / (x1 - x0)
        pos = x0 > 0.0
        with np.errstate(divide="ignore", invalid="ignore"):
            log = np.exp(np.log(y0) + np.log(y1 / y0) * np.log(x / x0) / np.log(x1 / x0))
        return np.where(pos, log, lin)


def read_decay_table(path, interpolation: str = "log") -> DecayTable:
    """A ``yarko_dadt_*.out`` table: D [km], tau [Myr]."""
    rows = [r for _, r in _data_lines(path)]
    if len(rows) < 2:
        raise ValueError(f"{path}: expected at least two rows 'D[km] tau[Myr]'")
    t = np.array([r[:2] for r in rows], dtype=float)
    if np.any(np.diff(t[:, 0]) <= 0):
        raise ValueError(f"{path}: diameters must increase")
    if np.any(t[:, 1] <= 0):
        raise ValueError(f"{path}: tau must be > 0")
    return DecayTable(t[:, 0] * KM, t[:, 1] * 1e6 * YEAR, str(path), interpolation)


def read_yarko_list(path) -> list[Path]:
    """``yarko.dat``: one decay-table file name per population (relative to the file's folder)."""
    path = Path(path)
    names = [ln.split()[0] for ln in read_text(path, "a Boulder yarko.dat list").splitlines()
             if ln.strip() and not ln.strip().startswith(("/*", "#"))]
    return [path.parent / n for n in names]


@dataclass(frozen=True)
class PopulationDecay:
    """``pop_decay.dat``: times [s] and a decay factor per population (columns)."""

    time: np.ndarray
    factor: np.ndarray  # (n_times, n_populations)

    def fraction_removed(self, column: int, t0: float, t1: float) -> float:
        """Fraction of a population removed between t0 and t1: 1 - f(t1)/f(t0)."""
        f = self.factor[:, column]
        f0, f1 = np.interp(t0, self.time, f), np.interp(t1, self.time, f)
        if f0 <= 0:
            return 0.0
        return float(min(max(1.0 - f1 / f0, 0.0), 1.0))


def read_pop_decay(path) -> PopulationDecay:
    rows = [r for _, r in _data_lines(path)]
    if len(rows) < 2:
        raise ValueError(f"{path}: expected at least two rows 't[yr] f_1 ... f_n'")
    width = min(len(r) for r in rows)
    t = np.array([r[:width] for r in rows], dtype=float)
    if np.any(np.diff(t[:, 0]) <= 0):
        raise ValueError(f"{path}: times must increase")
    return PopulationDecay(t[:, 0] * YEAR, t[:, 1:])


def read_transport(path, n_populations: int) -> np.ndarray:
    """``transport.dat``: matrix [i, j] of the fraction of bodies removed from i that join j."""
    rows = [r[0] for _, r in _data_lines(path)]
    n = int(n_populations)
    if len(rows) < n * n:
        raise ValueError(f"{path}: expected {n * n} fractions, found {len(rows)}")
    m = np.array(rows[: n * n], dtype=float).reshape(n, n)
    if np.any(m < 0) or np.any(m > 1):
        raise ValueError(f"{path}: transport fractions must be in [0, 1]")
    return m


@dataclass(frozen=True)
class BoulderIn:
    """``boulder.in``: input/output names, seed, options and output thresholds (SI)."""

    ib_name: str
    ob_name: str
    seed: int
    time_dependent_p_i: bool
    mass_ratio: float
    family_lr_pb_range: tuple[float, float]
    family_d_pb_min: float
    family_d_lf_min: float
    crater_d_pb_min: float | None = None
    crater_d_min: float | None = None


def read_boulder_in(path) -> BoulderIn:
    lines = [ln.strip() for ln in read_text(path, "a Boulder boulder.in").splitlines() if ln.strip()]
    try:
        ib, ob, seed, tdep, mfac = lines[0], lines[1], int(lines[2]), lines[3], float(lines[4])
        fam = _numbers(lines[5])
        crat = _numbers(lines[6]) if len(lines) > 6 else [None, None]
    except (IndexError, ValueError) as exc:
        raise ValueError(f"{path}: not a boulder.in file ({exc})") from exc
    return BoulderIn(ib, ob, seed, tdep.upper().startswith(("T", ".T")), mfac,
                     (fam[0], fam[1]), fam[2] * 1e-2, fam[3] * 1e-2,
                     None if crat[0] is None else crat[0] * 1e-2,
                     None if crat[1] is None else crat[1] * 1e-2)
