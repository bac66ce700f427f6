"""Checkpoints of the reaccumulation (Section 2.3): the HDF5 file a run restarts from.

The paper's runs cover 50,000 steps; ours are checkpointed every
``checkpoint_interval`` wall seconds and at the end. Checkpoints (our own HDF5, written
atomically) hold the full state: REBOUND's particles in their order, REBOUND's
collision-shuffling seed, the ballistic bodies, the escaped table and the merge log. A
resumed run continues bit for bit as if it had not been interrupted (the tree is rebuilt
every step in REBOUND 5, verified by the tests).

Layout: attributes (``format`` = :data:`CHECKPOINT_FORMAT`, the run's scalars and its
settings as JSON); groups ``rebound`` (id, x, v, m and the collision radii r), ``ballistic``,
``escaped``, ``merges`` and ``history``; datasets ``true_r``, ``spin`` ("merge_or_bounce"
only) and ``exempt/a``, ``exempt/b``. What goes in is the run's business
(:meth:`~sph.reaccumulation.nbody.Reaccumulation.write_checkpoint` and
:meth:`~sph.reaccumulation.nbody.Reaccumulation.resume`); this module writes and reads the
file and checks that a resumed run's settings agree with the stored ones.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from sph.reaccumulation.settings import ReaccumulationSettings

CHECKPOINT_FORMAT = "asteroid-breakups reaccumulation checkpoint"

#: Groups of a checkpoint (one array per key).
GROUPS = ("rebound", "ballistic", "escaped", "merges", "history")


def table_arrays(escaped, merges, history):
    """The run's tables (dicts of lists) as arrays: escaped, merges, history."""
    e = escaped
    esc = {"id": np.asarray(e["id"], np.int64), "t": np.asarray(e["t"], float), "m": np.asarray(e["m"], float),
           "r": np.asarray(e["r"], float), "x": np.asarray(e["x"], float).reshape(-1, 3),
           "v": np.asarray(e["v"], float).reshape(-1, 3), "distance": np.asarray(e["distance"], float)}
    mer = {"t": np.asarray(merges["t"], float), "survivor": np.asarray(merges["survivor"], np.int64),
           "absorbed": np.asarray(merges["absorbed"], np.int64)}
    hist = {k: np.asarray(v_) for k, v_ in history.items()}
    return esc, mer, hist


def write_checkpoint(path, attrs: dict, datasets: dict) -> None:
    """Write ``attrs`` (after the format tag) and ``datasets`` (HDF5 path -> array, in this
    order) to ``path`` atomically (a temporary file renamed over it)."""
    import h5py

    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with h5py.File(tmp, "w") as f:
        f.attrs.update({"format": CHECKPOINT_FORMAT, **attrs})
        for name, a in datasets.items():
            f.create_dataset(name, data=a)
    os.replace(tmp, path)


def read_checkpoint(checkpoint, settings: ReaccumulationSettings | None = None):
    """(settings, attributes, groups, datasets) of a checkpoint. ``settings`` (default: those
    stored) must agree with the stored ones on everything but the checkpoint cadence.
    ``groups``: :data:`GROUPS` as dicts of arrays; ``datasets``: true_r, spin (when stored),
    exempt/a and exempt/b."""
    from breakups.inputs import open_hdf5

    checkpoint = Path(checkpoint)
    with open_hdf5(checkpoint, "a reaccumulation checkpoint") as f:
        if f.attrs.get("format") != CHECKPOINT_FORMAT:
            raise ValueError(f"{checkpoint} is not a reaccumulation checkpoint")
        stored = ReaccumulationSettings.from_dict(json.loads(f.attrs["settings"]))
        if settings is None:
            settings = stored
        elif settings.physics_key() != stored.physics_key():
            diff = {k: (stored.physics_key()[k], v) for k, v in settings.physics_key().items()
                    if stored.physics_key()[k] != v}
            raise ValueError(f"{checkpoint}: settings differ from the checkpoint's (stored, given): {diff}")
        groups = {g: {k: f[g][k][()] for k in f[g]} for g in GROUPS}
        attrs = dict(f.attrs)
        datasets = {k: f[k][()] for k in ("true_r", "spin", "exempt/a", "exempt/b") if k in f}
    return settings, attrs, groups, datasets
