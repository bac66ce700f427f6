"""The SPH particle state: a struct of arrays (no particle objects).

Every per-particle quantity is one contiguous float64 (or int32) array, laid out
for the pair loops that read it. The deviatoric stress S is stored as its six
independent components in the order ``[xx, yy, zz, xy, xz, yz]`` (S is symmetric
and traceless; the trace is kept at round-off by the evolution equation).

``damage`` is the scalar damage D in [0, 1] itself. The fragmentation solver
evolves D^(1/3) (Benz & Asphaug 1994) internally and converts at the boundary, so
every reader of a ``ParticleState`` sees D.

``body`` tells which body a particle started in: ``TARGET`` (0) or ``IMPACTOR`` (1).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Body ids stored in :attr:`ParticleState.body`.
TARGET = 0
IMPACTOR = 1

#: Order of the six stored components of the symmetric deviatoric stress tensor.
STRESS_COMPONENTS = ("xx", "yy", "zz", "xy", "xz", "yz")

#: Per-particle arrays of a ParticleState with their trailing shape and dtype.
PARTICLE_FIELDS = {
    "x": ((3,), np.float64),       # position [m]
    "v": ((3,), np.float64),       # velocity [m/s]
    "m": ((), np.float64),         # mass [kg]
    "rho": ((), np.float64),       # density [kg/m^3]
    "u": ((), np.float64),         # specific internal energy [J/kg]
    "h": ((), np.float64),         # smoothing length [m]
    "p": ((), np.float64),         # pressure [Pa]
    "cs": ((), np.float64),        # sound speed [m/s]
    "S": ((6,), np.float64),       # deviatoric stress [Pa], STRESS_COMPONENTS order
    "damage": ((), np.float64),    # scalar damage D in [0, 1]
    "body": ((), np.int32),        # TARGET or IMPACTOR
}


@dataclass
class ParticleState:
    """State of N SPH particles at time ``t`` [s] (SI units throughout).

    Construct with all arrays (see :data:`PARTICLE_FIELDS`) or with
    :meth:`empty`. Arrays are converted to contiguous float64/int32 and their
    shapes checked in ``__post_init__``.
    """

    x: np.ndarray
    v: np.ndarray
    m: np.ndarray
    rho: np.ndarray
    u: np.ndarray
    h: np.ndarray
    p: np.ndarray
    cs: np.ndarray
    S: np.ndarray
    damage: np.ndarray
    body: np.ndarray
    t: float = 0.0

    def __post_init__(self) -> None:
        n = None
        for name, (tail, dtype) in PARTICLE_FIELDS.items():
            arr = np.ascontiguousarray(getattr(self, name), dtype=dtype)
            if n is None:
                n = arr.shape[0] if arr.ndim else -1
            if arr.shape != (n, *tail):
                raise ValueError(f"ParticleState.{name} must have shape {(n, *tail)} "
                                 f"(N = {n} from x), got {arr.shape}")
            object.__setattr__(self, name, arr)
        self.t = float(self.t)

    # -- construction ---------------------------------------------------------
    @classmethod
    def empty(cls, n: int, t: float = 0.0) -> "ParticleState":
        """All-zero state of ``n`` particles (body ids TARGET)."""
        if int(n) < 0:
            raise ValueError(f"n must be >= 0, got {n}")
        arrays = {name: np.zeros((int(n), *tail), dtype=dtype)
                  for name, (tail, dtype) in PARTICLE_FIELDS.items()}
        return cls(**arrays, t=t)

    @classmethod
    def concatenate(cls, states: list["ParticleState"]) -> "ParticleState":
        """Join states (e.g. target and impactor) into one; time from the first."""
        if not states:
            raise ValueError("states must not be empty")
        arrays = {name: np.concatenate([getattr(s, name) for s in states])
                  for name in PARTICLE_FIELDS}
        return cls(**arrays, t=states[0].t)

    def copy(self) -> "ParticleState":
        return ParticleState(**{name: getattr(self, name).copy() for name in PARTICLE_FIELDS},
                             t=self.t)

    def take(self, index) -> "ParticleState":
        """New state holding particles ``index`` (a permutation, index array or mask)."""
        return ParticleState(**{name: getattr(self, name)[index] for name in PARTICLE_FIELDS},
                             t=self.t)

    # -- sizes ------------------------------------------------------------------
    @property
    def n(self) -> int:
        return int(self.x.shape[0])

    def __len__(self) -> int:
        return self.n

    # -- conserved quantities and diagnostics ------------------------------------
    def total_mass(self) -> float:
        return float(self.m.sum())

    def momentum(self) -> np.ndarray:
        """Total linear momentum sum m v [kg m/s]."""
        return (self.m[:, None] * self.v).sum(axis=0)

    def angular_momentum(self, origin=(0.0, 0.0, 0.0)) -> np.ndarray:
        """Total angular momentum sum m (x - origin) x v [kg m^2/s]."""
        r = self.x - np.asarray(origin, dtype=np.float64)
        return (self.m[:, None] * np.cross(r, self.v)).sum(axis=0)

    def kinetic_energy(self) -> float:
        return float(0.5 * np.sum(self.m * np.einsum("ij,ij->i", self.v, self.v)))

    def internal_energy(self) -> float:
        return float(np.sum(self.m * self.u))

    def total_energy(self) -> float:
        """Kinetic + internal energy [J] (no gravity in the fragmentation phase)."""
        return self.kinetic_energy() + self.internal_energy()

    def centre_of_mass(self) -> np.ndarray:
        return (self.m[:, None] * self.x).sum(axis=0) / self.m.sum()

    def stress_tensor(self, i: int) -> np.ndarray:
        """Deviatoric stress of particle ``i`` as a symmetric 3x3 matrix."""
        xx, yy, zz, xy, xz, yz = self.S[i]
        return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])

    def arrays(self) -> dict[str, np.ndarray]:
        """The per-particle arrays by name (views, not copies)."""
        return {name: getattr(self, name) for name in PARTICLE_FIELDS}


__all__ = ["ParticleState", "PARTICLE_FIELDS", "STRESS_COMPONENTS", "TARGET", "IMPACTOR"]

