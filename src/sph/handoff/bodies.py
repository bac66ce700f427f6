"""The solid spheres of the N-body phase, and the radius of the sphere a particle becomes
(Eq. 12 of Sevecek et al. 2017)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Gravitational constant [m^3 kg^-1 s^-2], as used throughout the N-body phase.
G_SI = 6.674e-11


@dataclass
class Bodies:
    """Solid spheres: positions ``x`` [m] (N, 3), velocities ``v`` [m/s] (N, 3), masses ``m``
    [kg], radii ``r`` [m]."""

    x: np.ndarray
    v: np.ndarray
    m: np.ndarray
    r: np.ndarray

    def __post_init__(self):
        self.x = np.ascontiguousarray(self.x, dtype=np.float64)
        self.v = np.ascontiguousarray(self.v, dtype=np.float64)
        self.m = np.ascontiguousarray(self.m, dtype=np.float64)
        self.r = np.ascontiguousarray(self.r, dtype=np.float64)
        n = self.m.shape[0] if self.m.ndim == 1 else -1
        if n < 0 or self.r.shape != (n,) or self.x.shape != (n, 3) or self.v.shape != (n, 3):
            raise ValueError(f"Bodies needs x, v of shape (N, 3) and m, r of shape (N,), got x {self.x.shape}, "
                             f"v {self.v.shape}, m {self.m.shape}, r {self.r.shape}")
        if not (np.all(np.isfinite(self.x)) and np.all(np.isfinite(self.v))):
            raise ValueError("Bodies: positions and velocities must be finite")
        if not (np.all(np.isfinite(self.m)) and np.all(self.m > 0) and np.all(np.isfinite(self.r))
                and np.all(self.r > 0)):
            raise ValueError("Bodies: masses and radii must be finite and > 0")

    def __len__(self) -> int:
        return self.m.shape[0]

    @property
    def total_mass(self) -> float:
        return float(self.m.sum())

    @property
    def momentum(self) -> np.ndarray:
        return (self.m[:, None] * self.v).sum(axis=0)

    @property
    def volume(self) -> float:
        """Total volume sum(4/3 pi r^3) [m^3]."""
        return float(4.0 / 3.0 * np.pi * np.sum(self.r ** 3))

    def barycentre(self) -> tuple[np.ndarray, np.ndarray]:
        """Centre-of-mass position [m] and velocity [m/s]."""
        M = self.m.sum()
        return (self.m[:, None] * self.x).sum(axis=0) / M, (self.m[:, None] * self.v).sum(axis=0) / M

    def subset(self, index) -> "Bodies":
        return Bodies(self.x[index], self.v[index], self.m[index], self.r[index])



def sphere_radius(m, rho):
    """Radius of the sphere of mass m [kg] and density rho [kg/m^3]: (3 m / 4 pi rho)^(1/3), Eq. (12)."""
    return np.cbrt(3.0 * np.asarray(m, np.float64) / (4.0 * np.pi * np.asarray(rho, np.float64)))
