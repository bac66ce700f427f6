"""What a contact of two bodies does in the reaccumulation (Section 2.3 of Sevecek et al. 2017).

Perfect merging (the paper's pkdgrav runs, "perfect sticking only, no bouncing or friction"):
mass, momentum and volume are conserved and the merged body sits at the centre of mass.

Contacts found during a step (pairs not exempt, :mod:`~sph.reaccumulation.exemptions`)
follow ``collision_model``:

* ``"merge"`` (default; the paper's pkdgrav runs, "perfect sticking only, no bouncing"): every
  contact merges.
* ``"merge_or_bounce"`` (OpenSPH's reaccumulation preset, ``MergingCollisionHandler`` with an
  ``ElasticBounceHandler`` fallback): a pair merges when it is slow, |v_rel|^2 merge_limit <
  2 G (m_1 + m_2) / (R_1 + R_2) (OpenSPH: merge_limit 4, i.e. below half the mutual escape
  speed), and the merger would spin below breakup, |omega|^2 rotation_limit <= G M / R^3 with
  omega = L / (0.4 M R^2) and L the pair's spin plus orbital angular momentum about its centre
  of mass; otherwise it bounces, its relative velocity at the contact point split along the
  line of centres, the normal part reversed and scaled by restitution_normal (0.5) and the
  tangential part by restitution_tangent (1). A pair overlapping while it recedes (after a
  bounce) passes. Bodies then carry a spin angular momentum (zero at the hand-off: SPH
  particles have none), summed over their mergers; with restitution_tangent < 1 a bounce loses
  angular momentum, as in OpenSPH.

The functions work on REBOUND's particle rows (``raw``: x 0:3, v 3:6, m 9, r 10; see
:mod:`~sph.reaccumulation.nbody`) or on the ballistic bodies' arrays
(:mod:`~sph.reaccumulation.escape`); the run applies them in its REBOUND collision callback
and in the ballistic step.
"""
from __future__ import annotations

import math

import numpy as np

def _merge_into(raw, s, m2, x2, v2, r2):
    """Perfect merge of a body (m2, x2, v2, r2) into row s of ``raw``: the merged body has the
    summed mass and volume, the centre-of-mass position and the total momentum."""
    m1 = raw[s, 9]
    M = m1 + m2
    raw[s, 0:3] = (m1 * raw[s, 0:3] + m2 * x2) / M
    raw[s, 3:6] = (m1 * raw[s, 3:6] + m2 * v2) / M
    raw[s, 9] = M
    raw[s, 10] = np.cbrt(raw[s, 10] ** 3 + r2 ** 3)


def _encounter(m1, x1, v1, r1, L1, m2, x2, v2, r2, L2, dt, s):
    """The ``"merge_or_bounce"`` outcome of a contact found during a step of ``dt`` (module
    docstring), from end-of-step states (3-tuples; r true radii, L spin angular momenta).

    The contact point is found by moving the pair back on straight lines to where the spheres
    touch (at most dt). Returns ("pass", None) for a pair that does not approach there,
    ("merge", L) with the merger's spin angular momentum about its centre of mass, or
    ("bounce", (dv1, dv2)), the two velocity changes (momentum conserved)."""
    d = [x1[k] - x2[k] for k in range(3)]
    u = [v1[k] - v2[k] for k in range(3)]
    rs = r1 + r2
    d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
    du = d[0] * u[0] + d[1] * u[1] + d[2] * u[2]
    u2 = u[0] * u[0] + u[1] * u[1] + u[2] * u[2]
    if u2 == 0.0 or (d2 < rs * rs and du >= 0.0):
        return "pass", None  # at rest, or an overlapping pair that recedes
    tau = (du + math.sqrt(max(du * du - u2 * (d2 - rs * rs), 0.0))) / u2
    tau = min(max(tau, 0.0), dt)
    c = [d[k] - u[k] * tau for k in range(3)]
    cn = math.sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2])
    n = [c[k] / cn for k in range(3)] if cn > 0.0 else [d[k] / math.sqrt(d2) for k in range(3)]
    un = u[0] * n[0] + u[1] * n[1] + u[2] * n[2]
    if un >= 0.0:
        return "pass", None
    M = m1 + m2
    mu = m1 * m2 / M
    L = [L1[0] + L2[0] + mu * (d[1] * u[2] - d[2] * u[1]),
         L1[1] + L2[1] + mu * (d[2] * u[0] - d[0] * u[2]),
         L1[2] + L2[2] + mu * (d[0] * u[1] - d[1] * u[0])]
    R = (r1 ** 3 + r2 ** 3) ** (1.0 / 3.0)
    omega2 = (L[0] * L[0] + L[1] * L[1] + L[2] * L[2]) / (0.4 * M * R * R) ** 2
    if u2 * s.merge_limit < 2.0 * s.G * M / rs and omega2 * s.rotation_limit <= s.G * M / R ** 3:
        return "merge", L
    # u' = e_t u_t - e_n u_n in the pair's centre-of-mass frame
    du_ = [(s.restitution_tangent - 1.0) * (u[k] - un * n[k]) - (s.restitution_normal + 1.0) * un * n[k]
           for k in range(3)]
    return "bounce", ([m2 / M * du_[k] for k in range(3)], [-m1 / M * du_[k] for k in range(3)])



def _merge_bodies(b, s, a):
    """Perfect merge of body a into body s of the arrays ``b`` (dict x, v, m, r), as
    :func:`_merge_into` does for a REBOUND row."""
    M = b["m"][s] + b["m"][a]
    b["x"][s] = (b["m"][s] * b["x"][s] + b["m"][a] * b["x"][a]) / M
    b["v"][s] = (b["m"][s] * b["v"][s] + b["m"][a] * b["v"][a]) / M
    b["r"][s] = np.cbrt(b["r"][s] ** 3 + b["r"][a] ** 3)
    b["m"][s] = M


def _merged_spin(raw, spin, i, j, ui, uj):
    """Spin angular momentum of the merger of REBOUND rows i, j (ids ui, uj; ``spin`` per id):
    their spins plus their orbital angular momentum about the pair's centre of mass."""
    mi, mj = raw[i, 9], raw[j, 9]
    return (spin[ui] + spin[uj]
            + mi * mj / (mi + mj) * np.cross(raw[i, 0:3] - raw[j, 0:3], raw[i, 3:6] - raw[j, 3:6]))
