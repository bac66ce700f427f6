"""Sedov-Taylor point explosion in an ideal gas (gamma = 5/3, no strength)."""
import numpy as np
import pytest

from sph.fragmentation.config import Numerics, Physics
from sph.fragmentation.initial import lattice_body
from sph.fragmentation.integrator import Solver
from sph.fragmentation.kernels import kernel
from sph.fragmentation.materials import basalt

XI = 1.15167  # gamma = 5/3 (REFERENCE-FACTS)


def shock_radius(r, rho, r_max=1.0, nbins=80):
    """Radius of the peak of the radially binned density, refined by a parabola."""
    bins = np.linspace(0.0, r_max, nbins + 1)
    idx = np.digitize(r, bins)
    keep = [k for k in range(1, nbins + 1) if np.any(idx == k)]
    rb = np.array([r[idx == k].mean() for k in keep])
    db = np.array([rho[idx == k].mean() for k in keep])
    k = int(np.argmax(db))
    c = np.polyfit(rb[k - 1:k + 2], db[k - 1:k + 2], 2)
    return -c[1] / (2.0 * c[0])


def sedov_run(n, radii=(0.4, 0.7), conductivity=1.0):
    """Blast of E = 1 in a sphere of radius 1 (rho = 1), deposited with kernel weights
    within 2h of the centre; returns [(R_exact, R_measured)], the solver."""
    b = lattice_body(n, 2.0, 1.0, 1.2)
    r = np.linalg.norm(b.x, axis=1)
    w = np.array([kernel(ri, b.h[0]) for ri in r])
    b.u[:] = 1e-6 + w / np.sum(w * b.m)
    s = Solver(b, basalt(), Physics(eos="ideal_gas", gamma=5.0 / 3.0, strength=False,
                                    fracture=False),
               Numerics(criteria=("courant",), av_conductivity=conductivity))
    out = []
    for R in radii:
        s.run((R / XI) ** 2.5)  # R = xi (E t^2 / rho)^(1/5)
        st = s.state()
        out.append((R, shock_radius(np.linalg.norm(st.x, axis=1), st.rho)))
    return out, s


def test_sedov_taylor_shock_radius_within_5_percent_at_two_times():
    """R = 1.15167 (E t^2 / rho)^(1/5) within 5 % at R = 0.4 and 0.7 (N = 1e4, measured
    +0.5 % and -3.5 %), total energy conserved to 0.5 %.

    Price's (2008) artificial conductivity (alpha_u = 1) is on: without it the few hot
    particles of the point explosion keep most of the energy as heat (no heat exchange
    across SPH's contact discontinuity), the blast lags by 7-13 % and gets worse with N.
    """
    results, s = sedov_run(10_000)
    for R_exact, R in results:
        assert R == pytest.approx(R_exact, rel=0.05)
    H = s.history
    E = H["kinetic_energy"] + H["internal_energy"]
    assert abs(E[-1] - E[0]) < 5e-3 * E[0]
