"""Fragment catalogs: the survivors of the reaccumulation and the statistics of Section 3.

A :class:`Catalog` lists every fragment (the bodies left at the end of the reaccumulation and
the escaped ones), sorted by decreasing mass: mass, equivalent diameter (of a sphere of the
fragment's volume), position and velocity in the barycentric frame, how many SPH particles of
the target and of the impactor made it and their masses. Derived from it:

* the largest remnant (LR) and the largest fragment (LF), and whether an LR exists (see
  :func:`largest_remnant_exists`: the LR "does not exist" when no gap separates it from the
  SFD of the other fragments, as for the paper's supercatastrophic runs);
* the cumulative SFD N(>=D) (:func:`fits.sfd.cumulative`) and its fits of Eq. (15) and
  Eqs. (16)-(17) (:func:`fits.fit_power_law`, :func:`fits.fit_two_slope`);
* ejection speeds in the barycentric frame with the outliers above v_cut = 1 km/s removed,
  and their histogram (Fig. 2);
* directions of the velocities in the impact plane, in 5 deg bins (Fig. 3).

The HDF5 schema (written by :meth:`Catalog.write`, read by :func:`read_catalog`) is documented
in docs/catalog.md.
"""
from __future__ import annotations

import datetime
import json
import math
import os
from dataclasses import dataclass, field
from typing import ClassVar
from pathlib import Path

import numpy as np

from breakups.settings import Settings, integer, number, numbers, table
from sph.catalog import plots

CATALOG_FORMAT = "asteroid-breakups fragment catalog"
SCHEMA_VERSION = 1


# ---------------------------------------------------------------------------------------------
# Settings and geometry


@dataclass(frozen=True)
class ImpactGeometry(Settings):
    """Orientation of the impact: ``direction`` is the projectile's velocity (unit vector) and
    ``offset`` the unit vector, perpendicular to it, from the target's centre towards the
    projectile's line of flight (the impact-parameter direction). Angles in the impact plane
    are measured from -direction towards offset, so the projectile's velocity points at 180 deg
    and the point of impact lies at phi_imp (as in the paper's Fig. 3).

    The default is the geometry of :func:`sph.fragmentation.initial.impact_scene`: projectile moving along -x,
    offset along +y, impact plane xy (the angle is then atan2(v_y, v_x)).
    """

    TABLE: ClassVar[str] = "catalog.geometry"

    direction: tuple = numbers((-1.0, 0.0, 0.0))
    offset: tuple = numbers((0.0, 1.0, 0.0))

    def _check(self):
        d = np.asarray(self.direction, float)
        o = np.asarray(self.offset, float)
        if d.shape != (3,) or o.shape != (3,) or not (np.linalg.norm(d) > 0 and np.linalg.norm(o) > 0):
            raise ValueError("ImpactGeometry: direction and offset must be non-zero 3-vectors")
        d = d / np.linalg.norm(d)
        o = o - (o @ d) * d
        if np.linalg.norm(o) < 1e-9:
            raise ValueError("ImpactGeometry: offset must not be parallel to direction")
        object.__setattr__(self, "direction", tuple(float(c) for c in d))
        object.__setattr__(self, "offset", tuple(float(c) for c in o / np.linalg.norm(o)))

    def angles(self, v) -> np.ndarray:
        """Direction of each velocity (N, 3) projected on the impact plane, in [0, 360) deg."""
        v = np.atleast_2d(np.asarray(v, float))
        e1 = -np.asarray(self.direction)
        e2 = np.asarray(self.offset)
        return np.degrees(np.arctan2(v @ e2, v @ e1)) % 360.0


@dataclass(frozen=True)
class CatalogSettings(Settings):
    """How the derived statistics are computed.

    v_cut
        Fragments faster than this [m/s] in the barycentric frame are outliers (mostly
        remnants of the projectile), left out of the speed and angle histograms (1 km/s).
    speed_bins_per_decade, speed_min
        Logarithmic bins of the speed histogram from speed_min [m/s] to v_cut.
    angle_bin
        Width [deg] of the bins of the angular distribution in the impact plane (5).
    gap_factor, gap_fit_count, second_gap_factor, remnant_fraction
        Largest-remnant criterion (:func:`largest_remnant_exists`).
    fit_min_particles
        Lower end of the SFD fit window: the diameter of a fragment of this many SPH particles
        of the median mass (the resolution limit). The upper end is the largest fragment.
    geometry
        The impact plane and the projectile's direction (:class:`ImpactGeometry`).
    """

    TABLE: ClassVar[str] = "catalog"

    v_cut: float = number(1000.0, "m/s", low=0.0, low_open=True)
    speed_bins_per_decade: int = integer(8, low=1)
    speed_min: float = number(0.1, "m/s", low=0.0, low_open=True)
    angle_bin: float = number(5.0, "deg", low=1e-3, high=360.0)
    gap_factor: float = number(1.5, low=1.0)
    gap_fit_count: int = integer(10, low=4)
    second_gap_factor: float = number(2.0, low=1.0)
    remnant_fraction: float = number(0.1, low=0.0, high=1.0)
    fit_min_particles: int = integer(8, low=1)
    geometry: ImpactGeometry = table(ImpactGeometry)

    def _check(self):
        if self.speed_min >= self.v_cut:
            raise ValueError(f"catalog.speed_min must be < v_cut = {self.v_cut:g} m/s, got {self.speed_min:g}")
        if abs(360.0 / self.angle_bin - round(360.0 / self.angle_bin)) > 1e-9:
            raise ValueError(f"catalog.angle_bin must divide 360 deg, got {self.angle_bin:g}")


# ---------------------------------------------------------------------------------------------
# Largest remnant


def largest_remnant_exists(diameter, mass, total_mass, gap_factor: float = 1.5, fit_count: int = 10,
                           second_gap_factor: float = 2.0, remnant_fraction: float = 0.1) -> bool:
    """Whether a gap separates the largest body from the other fragments (Section 3.1).

    ``diameter``, ``mass`` sorted by decreasing mass. The largest body is a largest remnant if

    * it is the only body, or it holds at least half of ``total_mass``; or
    * it is at least ``second_gap_factor`` times larger in diameter than the second-largest
      body (the paper's gap between the largest remnant and the largest fragment), or at
      least ``gap_factor`` times and holds ``remnant_fraction`` of ``total_mass`` (the usual
      bound of supercatastrophic events, M_lr < 0.1 M_pb); or
    * it is at least ``gap_factor`` times larger in diameter than the SFD of the others
      predicts for N = 1: log10 N(>=D) = q log10 D + c is fitted (least squares) to the next
      ``fit_count`` bodies (ranks N = 2, 3, ...) and extrapolated to N = 1; with fewer than 4
      other bodies, than the second largest body.

    For a power-law SFD without a separate largest remnant the largest body sits on the
    extrapolation (ratio about 1); the paper's supercatastrophic runs, whose SFD steepens at
    large sizes, fall below the factor.
    """
    d = np.asarray(diameter, float)
    m = np.asarray(mass, float)
    if d.size == 0:
        return False
    if d.size == 1 or m[0] >= 0.5 * total_mass or d[0] >= second_gap_factor * d[1]:
        return True
    if m[0] >= remnant_fraction * total_mass and d[0] >= gap_factor * d[1]:
        return True
    others = d[1:1 + fit_count]
    if others.size < 4 or np.unique(others).size < 2:
        return bool(d[0] >= gap_factor * d[1])
    rank = np.arange(2, 2 + others.size, dtype=float)
    q, c = np.polyfit(np.log10(others), np.log10(rank), 1)
    if not q < 0:
        return bool(d[0] >= gap_factor * d[1])
    d_extrapolated = 10.0 ** (-c / q)
    return bool(d[0] >= gap_factor * d_extrapolated)


# ---------------------------------------------------------------------------------------------
# The catalog


def _final_owner(n_initial: int, survivor, absorbed) -> np.ndarray:
    """Id of the body each initial body ended in, following the merge log in order."""
    parent = np.arange(n_initial, dtype=np.int64)
    for s, a in zip(np.asarray(survivor, np.int64), np.asarray(absorbed, np.int64)):
        parent[a] = s
    # resolve chains (an absorber may itself be absorbed later): iterate to the fixed point
    while True:
        nxt = parent[parent]
        if np.array_equal(nxt, parent):
            return parent
        parent = nxt


@dataclass
class Catalog:
    """A fragment catalog (module docstring). Per-fragment arrays are sorted by decreasing mass.

    Arrays: ``mass`` [kg], ``diameter`` [m], ``position`` (N, 3) [m], ``velocity`` (N, 3) [m/s]
    (barycentric), ``n_particles``, ``n_target_particles``, ``n_impactor_particles``,
    ``mass_target``, ``mass_impactor`` [kg], ``escaped`` (bool), ``t_escape`` [s] (NaN if not).
    Scalars: ``total_mass`` (M_tot = M_target + m_projectile, vapour included),
    ``target_mass``, ``impactor_mass``, ``largest_remnant_exists``,
    ``largest_remnant_fraction`` (M_lr / M_tot, NaN when no LR exists) and
    ``largest_fragment_fraction`` (M_lf / M_tot: the largest body that is not the LR).
    ``config`` is the run's configuration; ``tables`` holds the vapour, escaped and merge tables,
    the hand-off conditions and the reaccumulation history; ``meta`` the seed, code version,
    stage wall times and run facts.
    """

    mass: np.ndarray
    diameter: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    n_particles: np.ndarray
    n_target_particles: np.ndarray
    n_impactor_particles: np.ndarray
    mass_target: np.ndarray
    mass_impactor: np.ndarray
    escaped: np.ndarray
    t_escape: np.ndarray
    total_mass: float
    target_mass: float
    impactor_mass: float
    vapour_mass: float
    settings: CatalogSettings
    config: dict = field(default_factory=dict)
    meta: dict = field(default_factory=dict)
    tables: dict = field(default_factory=dict)
    particle_fragment: np.ndarray | None = None

    # -- basic derived quantities --------------------------------------------------------------
    @property
    def n_fragments(self) -> int:
        return int(self.mass.size)

    @property
    def largest_remnant_exists(self) -> bool:
        return largest_remnant_exists(self.diameter, self.mass, self.total_mass, self.settings.gap_factor,
                                      self.settings.gap_fit_count, self.settings.second_gap_factor,
                                      self.settings.remnant_fraction)

    @property
    def largest_remnant_fraction(self) -> float:
        """M_lr / M_tot, NaN when no largest remnant exists."""
        if self.n_fragments == 0 or not self.largest_remnant_exists:
            return float("nan")
        return float(self.mass[0] / self.total_mass)

    @property
    def largest_fragment_fraction(self) -> float:
        """M_lf / M_tot: the second body when an LR exists, else the largest body; NaN if none."""
        k = 1 if self.largest_remnant_exists else 0
        return float(self.mass[k] / self.total_mass) if self.n_fragments > k else float("nan")

    def barycentre(self) -> tuple[np.ndarray, np.ndarray]:
        M = self.mass.sum()
        return (self.mass[:, None] * self.position).sum(0) / M, (self.mass[:, None] * self.velocity).sum(0) / M

    def ejection_speeds(self, *, with_outliers: bool = False) -> np.ndarray:
        """Speeds [m/s] in the barycentric frame of the fragments other than the largest remnant,
        without the outliers above v_cut (unless ``with_outliers``)."""
        v = np.linalg.norm(self.velocity - self.barycentre()[1], axis=1)
        v = v[1:] if self.largest_remnant_exists else v
        return v if with_outliers else v[v <= self.settings.v_cut]

    def _histogram_selection(self) -> np.ndarray:
        v = np.linalg.norm(self.velocity - self.barycentre()[1], axis=1)
        sel = v <= self.settings.v_cut
        if self.largest_remnant_exists and sel.size:
            sel[0] = False
        return sel

    def speed_histogram(self) -> tuple[np.ndarray, np.ndarray]:
        """(bin edges [m/s], counts dN) of the ejection speeds, log bins up to v_cut (Fig. 2)."""
        s = self.settings
        n_bins = max(1, int(round(s.speed_bins_per_decade * math.log10(s.v_cut / s.speed_min))))
        edges = np.logspace(math.log10(s.speed_min), math.log10(s.v_cut), n_bins + 1)
        v = np.clip(self.ejection_speeds(), s.speed_min, s.v_cut)
        return edges, np.histogram(v, bins=edges)[0]

    def angle_histogram(self) -> tuple[np.ndarray, np.ndarray]:
        """(bin edges [deg], counts) of the velocity directions in the impact plane (Fig. 3)."""
        s = self.settings
        edges = np.linspace(0.0, 360.0, int(round(360.0 / s.angle_bin)) + 1)
        sel = self._histogram_selection()
        ang = s.geometry.angles(self.velocity[sel] - self.barycentre()[1])
        return edges, np.histogram(ang, bins=edges)[0]

    def sfd(self, *, without_largest_remnant: bool = False):
        """Cumulative SFD N(>=D) of the fragments (fits.sfd.CumulativeSFD)."""
        from fits.sfd import cumulative

        d = self.diameter[1:] if (without_largest_remnant and self.largest_remnant_exists) else self.diameter
        return cumulative(d)

    def fit_window(self) -> tuple[float, float]:
        """(d_min, d_max) [m] of the SFD fits: fit_min_particles particles to the largest fragment.

        A particle's mass is the mean over all particles (total mass over particle count): with
        lighter impactor particles among the ejecta, a median over fragments would put d_min
        below a single target particle and fit the spray of single particles."""
        per_particle = (float(self.mass.sum() / np.maximum(self.n_particles, 1).sum())
                        if self.n_fragments else 0.0)
        rho = float(self.mass.sum() / (np.pi / 6.0 * np.sum(self.diameter ** 3))) if self.n_fragments else 1.0
        d_min = (6.0 * self.settings.fit_min_particles * per_particle / (np.pi * rho)) ** (1.0 / 3.0)
        k = 1 if self.largest_remnant_exists else 0
        d_max = float(self.diameter[k]) if self.n_fragments > k else d_min
        return float(d_min), d_max

    def fits(self) -> dict:
        """Eq. (15) and Eqs. (16)-(17) fitted to the SFD without the largest remnant, over
        :meth:`fit_window`. Each entry is a fits.sfd result or the reason the fit failed."""
        import fits

        out = {}
        if self.n_fragments - (1 if self.largest_remnant_exists else 0) < 3:
            return {"power_law": "fewer than 3 fragments", "two_slope": "fewer than 3 fragments"}
        sfd = self.sfd(without_largest_remnant=True)
        lo, hi = self.fit_window()
        if hi <= lo:
            why = (f"no fragment of >= {self.settings.fit_min_particles} particles besides the "
                   f"largest remnant (largest fragment {hi:.4g} m < d_min {lo:.4g} m)")
            return {"power_law": why, "two_slope": why}
        for name, fn in (("power_law", fits.fit_power_law), ("two_slope", fits.fit_two_slope)):
            try:
                out[name] = fn(sfd, d_min=lo, d_max=hi)
            except (ValueError, RuntimeError) as exc:
                out[name] = str(exc)
        return out

    def summary(self) -> dict:
        """The numbers the paper reports for a run."""
        f = self.fits()
        pl = f.get("power_law")
        return {"n_fragments": self.n_fragments, "largest_remnant_exists": self.largest_remnant_exists,
                "M_lr/M_tot": self.largest_remnant_fraction, "M_lf/M_tot": self.largest_fragment_fraction,
                "M_lr/M_pb": (self.mass[0] / self.target_mass if self.largest_remnant_exists else float("nan")),
                "M_lf/M_pb": (self.mass[1 if self.largest_remnant_exists else 0] / self.target_mass
                              if self.n_fragments > (1 if self.largest_remnant_exists else 0) else float("nan")),
                "q": getattr(pl, "q", float("nan")), "c": getattr(pl, "c", float("nan")),
                "vapour_fraction": self.vapour_mass / self.total_mass,
                "n_outliers": int(self.ejection_speeds(with_outliers=True).size - self.ejection_speeds().size)}

    # -- HDF5 ----------------------------------------------------------------------------------
    def write(self, path) -> Path:
        """Write the catalog to ``path`` (HDF5, schema in docs/catalog.md), atomically."""
        import h5py

        import breakups

        path = Path(path)
        tmp = path.with_name(path.name + ".tmp")
        with h5py.File(tmp, "w") as f:
            f.attrs["format"] = CATALOG_FORMAT
            f.attrs["schema_version"] = SCHEMA_VERSION
            f.attrs["code_version"] = self.meta.get("code_version", breakups.__version__)
            f.attrs["created"] = self.meta.get("created", datetime.datetime.now(datetime.timezone.utc).isoformat())
            f.attrs["seed"] = int(self.meta.get("seed", -1))
            f.attrs["config"] = json.dumps(self.config)
            f.attrs["catalog_settings"] = json.dumps(self.settings.to_dict())
            f.attrs["meta"] = json.dumps({k: v for k, v in self.meta.items()
                                          if k not in ("code_version", "created", "seed", "timings")})
            for k in ("total_mass", "target_mass", "impactor_mass", "vapour_mass"):
                f.attrs[k] = float(getattr(self, k))
            f.attrs["largest_remnant_exists"] = self.largest_remnant_exists
            f.attrs["largest_remnant_fraction"] = self.largest_remnant_fraction
            f.attrs["largest_fragment_fraction"] = self.largest_fragment_fraction
            f.attrs["n_fragments"] = self.n_fragments
            g = f.create_group("fragments")
            for k in ("mass", "diameter", "position", "velocity", "n_particles", "n_target_particles",
                      "n_impactor_particles", "mass_target", "mass_impactor", "escaped", "t_escape"):
                g.create_dataset(k, data=getattr(self, k))
            if self.particle_fragment is not None:
                f.create_dataset("particles/fragment", data=self.particle_fragment)
            t = f.create_group("timings")
            for k, v in self.meta.get("timings", {}).items():
                t.attrs[k] = float(v)
            d = f.create_group("derived")
            sfd = self.sfd() if self.n_fragments else None
            if sfd is not None:
                d.create_dataset("sfd_diameter", data=sfd.diameter)
                d.create_dataset("sfd_number", data=sfd.number)
            e, c = self.speed_histogram()
            d.create_dataset("speed_edges", data=e)
            d.create_dataset("speed_counts", data=c)
            e, c = self.angle_histogram()
            d.create_dataset("angle_edges", data=e)
            d.create_dataset("angle_counts", data=c)
            d.attrs["fit_window"] = self.fit_window() if self.n_fragments else (np.nan, np.nan)
            for name, res in self.fits().items():
                fg = d.create_group(f"fit_{name}")
                if isinstance(res, str):
                    fg.attrs["error"] = res
                else:
                    for k, v in vars(res).items():
                        fg.attrs[k] = v
            for name, values in self.tables.items():
                tg = f.create_group(f"tables/{name}")
                for k, v in values.items():
                    if isinstance(v, np.ndarray):
                        tg.create_dataset(k, data=v)
                    else:
                        tg.attrs[k] = json.dumps(v) if isinstance(v, (dict, list)) else v
        os.replace(tmp, path)
        return path

    # -- plots ---------------------------------------------------------------------------------
    def plot_sfd(self, path) -> Path:
        """PNG of the cumulative SFD, the largest remnant and the sound fits (:func:`sph.catalog.plots.plot_sfd`)."""
        return plots.plot_sfd(self, path)

    def plot_speeds(self, path) -> Path:
        """PNG of the histogram of ejection speeds, Fig. 2 (:func:`sph.catalog.plots.plot_speeds`)."""
        return plots.plot_speeds(self, path)

    def plot_angles(self, path) -> Path:
        """PNG polar histogram of the directions in the impact plane (:func:`sph.catalog.plots.plot_angles`)."""
        return plots.plot_angles(self, path)

    def plot_all(self, prefix) -> list[Path]:
        """<prefix>_sfd.png, <prefix>_speeds.png, <prefix>_angles.png (:func:`sph.catalog.plots.plot_all`)."""
        return plots.plot_all(self, prefix)


# ---------------------------------------------------------------------------------------------
# Building and reading


def build_catalog(state, handoff, reaccumulation, settings: CatalogSettings = CatalogSettings(), *,
                  config: dict | None = None, meta: dict | None = None) -> Catalog:
    """The catalog of a run from its SPH ``state`` (masses and body ids of the particles), its
    :class:`~sph.handoff.spheres.HandoffResult` and its :class:`~sph.reaccumulation.nbody.ReaccumulationResult`.

    Every SPH particle is traced through the hand-off (its sphere, then the contact merging) and
    the merge log of the reaccumulation to the fragment it ended in, so each fragment knows how
    many particles of the target and of the impactor it holds.
    """
    m_sph = np.asarray(state.m, float)
    body_sph = np.asarray(state.body)
    n0 = len(handoff.bodies)
    owner = _final_owner(n0, reaccumulation.merges["survivor"], reaccumulation.merges["absorbed"])
    ids, frag, escaped = reaccumulation.fragments()
    if ids.size and (ids.max() >= n0 or np.unique(ids).size != ids.size):
        raise ValueError("reaccumulation result ids do not match the hand-off bodies")
    row_of = np.full(n0, -1, np.int64)
    row_of[ids] = np.arange(ids.size)
    t_esc = np.full(ids.size, np.nan)
    esc_t = dict(zip(reaccumulation.escaped["id"].tolist(), reaccumulation.escaped["t"].tolist()))
    for k in np.flatnonzero(escaped):
        t_esc[k] = esc_t[int(ids[k])]
    pb = np.asarray(handoff.particle_body)
    cond = pb >= 0
    prow = np.full(pb.size, -1, np.int64)
    prow[cond] = row_of[owner[pb[cond]]]
    if np.any(prow[cond] < 0):
        raise ValueError("some SPH particles end in no fragment: the merge log is incomplete")
    nf = ids.size
    is_t = cond & (body_sph == 0)
    is_i = cond & (body_sph != 0)
    n_t = np.bincount(prow[is_t], minlength=nf)
    n_i = np.bincount(prow[is_i], minlength=nf)
    m_t = np.bincount(prow[is_t], weights=m_sph[is_t], minlength=nf)
    m_i = np.bincount(prow[is_i], weights=m_sph[is_i], minlength=nf)
    order = np.argsort(-frag.m, kind="stable")
    inverse = np.empty(nf, np.int64)
    inverse[order] = np.arange(nf)
    pf = np.full(pb.size, -1, np.int64)
    pf[cond] = inverse[prow[cond]]
    # barycentric frame of all fragments (the hand-off frame up to the momentum of the vapour)
    M = frag.m.sum()
    xc = (frag.m[:, None] * frag.x).sum(0) / M
    vc = (frag.m[:, None] * frag.v).sum(0) / M
    meta = dict(meta or {})
    meta.setdefault("v_esc", reaccumulation.v_esc)
    meta.setdefault("t_end", reaccumulation.t_end)
    meta.setdefault("t_handoff", handoff.t_handoff)
    meta.setdefault("stop_reason", reaccumulation.stop_reason)
    meta.setdefault("reaccumulation_steps", reaccumulation.steps)
    meta.setdefault("cutoff_radius", reaccumulation.cutoff_radius)
    meta.setdefault("frame_shift_x", (handoff.frame_x + xc).tolist())
    meta.setdefault("frame_shift_v", (handoff.frame_v + vc).tolist())
    meta["parent"] = {k: float(v) for k, v in handoff.parent.items()}
    vap = handoff.vapour
    tables = {
        "vapour": {"index": vap.index, "m": vap.m, "x": vap.x - xc, "v": vap.v - vc, "u": vap.u, "body": vap.body},
        "escaped": dict(reaccumulation.escaped),
        "merges": dict(reaccumulation.merges),
        "history": dict(reaccumulation.history),
        "handoff_conditions": {
            "name": np.array([c.name for c in handoff.conditions], dtype="S"),
            "value": np.array([c.value for c in handoff.conditions], float),
            "threshold": np.array([c.threshold for c in handoff.conditions], float),
            "satisfied": np.array([-1 if c.satisfied is None else int(c.satisfied) for c in handoff.conditions]),
            "detail": np.array([c.detail for c in handoff.conditions], dtype="S"),
        },
    }
    return Catalog(
        mass=frag.m[order], diameter=2.0 * frag.r[order], position=frag.x[order] - xc, velocity=frag.v[order] - vc,
        n_particles=(n_t + n_i)[order], n_target_particles=n_t[order], n_impactor_particles=n_i[order],
        mass_target=m_t[order], mass_impactor=m_i[order], escaped=escaped[order], t_escape=t_esc[order],
        total_mass=float(m_sph.sum()), target_mass=float(m_sph[body_sph == 0].sum()),
        impactor_mass=float(m_sph[body_sph != 0].sum()), vapour_mass=float(vap.total_mass), settings=settings,
        config=dict(config or {}), meta=meta, tables=tables, particle_fragment=pf)


def read_catalog(path) -> Catalog:
    """Read a catalog written by :meth:`Catalog.write`."""
    import h5py

    from breakups.inputs import open_hdf5

    path = Path(path)
    with open_hdf5(path, "a fragment catalog") as f:
        if f.attrs.get("format") != CATALOG_FORMAT:
            raise ValueError(f"{path} is not a fragment catalog (format attribute "
                             f"{f.attrs.get('format')!r}, expected {CATALOG_FORMAT!r})")
        if int(f.attrs["schema_version"]) > SCHEMA_VERSION:
            raise ValueError(f"{path}: schema version {int(f.attrs['schema_version'])} is newer than this "
                             f"reader's ({SCHEMA_VERSION})")
        g = f["fragments"]
        arrays = {k: g[k][()] for k in g}
        meta = json.loads(f.attrs["meta"])
        meta.update({"code_version": str(f.attrs["code_version"]), "created": str(f.attrs["created"]),
                     "seed": int(f.attrs["seed"]),
                     "timings": {k: float(v) for k, v in f["timings"].attrs.items()}})
        tables = {}
        if "tables" in f:
            for name, tg in f["tables"].items():
                t = {k: tg[k][()] for k in tg}
                t.update({k: json.loads(v) if isinstance(v, str) and v[:1] in "[{" else v for k, v in tg.attrs.items()})
                tables[name] = t
        pf = f["particles/fragment"][()] if "particles" in f else None
        cat = Catalog(**arrays, total_mass=float(f.attrs["total_mass"]), target_mass=float(f.attrs["target_mass"]),
                      impactor_mass=float(f.attrs["impactor_mass"]), vapour_mass=float(f.attrs["vapour_mass"]),
                      settings=CatalogSettings.from_dict(json.loads(f.attrs["catalog_settings"])),
                      config=json.loads(f.attrs["config"]), meta=meta, tables=tables, particle_fragment=pf)
    return cat
