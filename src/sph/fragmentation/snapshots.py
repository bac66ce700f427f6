r"""HDF5 snapshots of the fragmentation phase: writer (atomic) and reader.

Layout (``format = "breakups-sph-snapshot"``, ``format_version = 1``)::

    /                 attrs: format, format_version, time [s], n_particles,
                             breakups_version, seed, config (TOML text of the full
                             FragmentationConfig, "" if none), stress_components
                             ("xx yy zz xy xz yz"), units, any extra attrs
    /particles/x      (N, 3) position [m]          /particles/v  (N, 3) velocity [m/s]
    /particles/h      (N,)   smoothing length [m]  /particles/m  (N,)   mass [kg]
    /particles/rho    (N,)   density [kg/m^3]      /particles/u  (N,)   specific energy [J/kg]
    /particles/p      (N,)   pressure [Pa]         /particles/S  (N, 6) deviatoric stress [Pa]
    /particles/cs     (N,)   sound speed [m/s]     /particles/damage (N,) D in [0, 1]
    /particles/body   (N,)   int32, 0 target, 1 impactor
    /diagnostics/*    optional per-step diagnostics (time, dt, criterion, ...)
    /checkpoint/*     optional solver state needed to resume (see sph.fragmentation.runner)

Writes go to a temporary file in the same folder, then ``os.replace``
(:func:`breakups.atomic.atomic_path`): a reader never sees a half-written snapshot
and a crash leaves the previous file intact.
The state is written as the solver holds it after the rheology limits of its
last stage (yielded S, capped damage).
"""
from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np

from breakups.inputs import open_hdf5

from sph.fragmentation.state import PARTICLE_FIELDS, STRESS_COMPONENTS, ParticleState

FORMAT = "breakups-sph-snapshot"
FORMAT_VERSION = 1
UNITS = ("x m; v m/s; h m; m kg; rho kg/m3; u J/kg; p Pa; cs m/s; S Pa; damage 1; body 1")


def _write_group(group, data: dict):
    for key, value in data.items():
        if isinstance(value, dict):
            _write_group(group.create_group(key), value)
        elif isinstance(value, str):
            group.attrs[key] = value
        else:
            arr = np.asarray(value)
            if arr.ndim == 0:
                group.attrs[key] = arr
            else:
                group.create_dataset(key, data=arr, compression=None)


def _read_group(group) -> dict:
    out = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in group.attrs.items()}
    for key, item in group.items():
        out[key] = _read_group(item) if isinstance(item, h5py.Group) else item[()]
    return out


def write_snapshot(path, state: ParticleState, config=None, *, seed=None, diagnostics=None,
                   checkpoint=None, attrs=None) -> Path:
    """Write ``state`` to ``path`` atomically; returns the path.

    ``config``: a :class:`sph.fragmentation.config.FragmentationConfig` (stored as TOML; its seed is
    used unless ``seed`` is given). ``diagnostics`` / ``checkpoint``: dicts of
    arrays (nested dicts become groups, strings and scalars attributes).
    """
    from breakups import __version__
    from breakups.atomic import atomic_path

    path = Path(path)
    if seed is None and config is not None:
        seed = config.seed
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        f.attrs["format"] = FORMAT
        f.attrs["format_version"] = FORMAT_VERSION
        f.attrs["time"] = float(state.t)
        f.attrs["n_particles"] = state.n
        f.attrs["breakups_version"] = __version__
        f.attrs["seed"] = -1 if seed is None else int(seed)
        f.attrs["config"] = "" if config is None else config.to_toml()
        f.attrs["stress_components"] = " ".join(STRESS_COMPONENTS)
        f.attrs["units"] = UNITS
        for k, v in (attrs or {}).items():
            f.attrs[k] = v
        g = f.create_group("particles")
        for name, arr in state.arrays().items():
            g.create_dataset(name, data=arr)
        if diagnostics:
            _write_group(f.create_group("diagnostics"), diagnostics)
        if checkpoint:
            _write_group(f.create_group("checkpoint"), checkpoint)
    return path


class Snapshot:
    """A snapshot read back: ``state``, ``time``, ``attrs``, ``config`` and optional groups."""

    def __init__(self, state, attrs, diagnostics, checkpoint):
        self.state = state
        self.attrs = attrs
        self.diagnostics = diagnostics
        self.checkpoint = checkpoint

    @property
    def time(self) -> float:
        return float(self.attrs["time"])

    @property
    def seed(self) -> int:
        return int(self.attrs["seed"])

    @property
    def version(self) -> str:
        return str(self.attrs["breakups_version"])

    @property
    def config(self):
        """The stored :class:`sph.fragmentation.config.FragmentationConfig` (None if none was stored)."""
        text = self.attrs.get("config", "")
        if not text:
            return None
        from sph.fragmentation.config import FragmentationConfig

        return FragmentationConfig.from_toml(text)


def read_snapshot(path, *, groups: bool = True) -> Snapshot:
    """Read a snapshot written by :func:`write_snapshot` (``groups``: also diagnostics/checkpoint)."""
    path = Path(path)
    with open_hdf5(path, "an SPH snapshot") as f:
        if f.attrs.get("format") != FORMAT:
            raise ValueError(f"{path} is not a {FORMAT} file (format = {f.attrs.get('format')!r})")
        attrs = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}
        g = f["particles"]
        missing = [k for k in PARTICLE_FIELDS if k not in g]
        if missing:
            raise ValueError(f"{path}: particles group lacks {', '.join(missing)}")
        arrays = {k: g[k][()] for k in PARTICLE_FIELDS}
        diagnostics = _read_group(f["diagnostics"]) if groups and "diagnostics" in f else None
        checkpoint = _read_group(f["checkpoint"]) if groups and "checkpoint" in f else None
    state = ParticleState(**arrays, t=float(attrs["time"]))
    return Snapshot(state, attrs, diagnostics, checkpoint)
