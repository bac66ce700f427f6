"""A small 10 km impact through the public API: physics signs, files, resume, failures."""
import math

import numpy as np
import pytest

from sph.fragmentation.config import FragmentationConfig, Scene
from sph.fragmentation.runner import FragmentationRun, run
from sph.fragmentation.integrator import SimulationError
from sph.fragmentation.snapshots import read_snapshot
from sph.fragmentation.state import IMPACTOR, TARGET

T_END = 0.25


def _config(**kw):
    # the paper's reference impact (10 km basalt target, 1 km projectile, 5 km/s, 45 deg),
    # at 2,000 target particles
    return FragmentationConfig(scene=Scene(d_proj=1e3, n_target=2000), t_handoff=T_END,
                               output_times=(0.1,), seed=7, **kw)


@pytest.fixture(scope="module")
def impact(tmp_path_factory):
    path = tmp_path_factory.mktemp("impact") / "impact.h5"
    r = FragmentationRun(_config(), snapshot_path=path)
    state = r.run(progress=False)
    return r, state, path


def test_damage_grows_from_the_impact_point(impact):
    r, state, path = impact
    tgt = state.body == TARGET
    # contact point on the target's surface along the line of centres (phi = 45 deg)
    contact = 5e3 * np.array([math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0])
    dist = np.linalg.norm(state.x - contact, axis=1)
    D = state.damage
    near = tgt & (dist < 2.5e3)
    far = tgt & (dist > 7e3)
    # measured 0.026 with the default damage radius R_s = 2h (0.2 with the volume radius, whose
    # growth rate c_g / R_s is 3.9x higher)
    assert D[near].mean() > 0.01
    assert D[far].max() < 1e-6           # the stress wave has not got there (c_l t = 1.1 km)
    earlier = read_snapshot(path.with_name("impact_snapshots") / "t_0000.100000s.h5").state
    assert D[near].mean() > earlier.damage[near].mean() > 0.0
    assert np.all((D >= 0.0) & (D <= 1.0))
    # damage is irreversible, particle by particle (snapshots are in the original order)
    assert np.all(D >= earlier.damage - 1e-12), (earlier.damage - D).max()


def test_momentum_and_energy_are_conserved(impact):
    r, state, _ = impact
    H = r.solver.history
    p = np.asarray(H["momentum"])
    assert np.abs(p - p[0]).max() < 1e-13 * np.linalg.norm(p[0])
    E = H["kinetic_energy"] + H["internal_energy"]
    # stated bound for this run: 1e-3 of the impact energy (measured ~1e-5)
    assert np.abs(E - E[0]).max() < 1e-3 * E[0]
    # the impactor has decelerated: energy went into the target and into heat
    imp = state.body == IMPACTOR
    assert np.mean(state.v[imp, 0]) > -5e3 * 0.9


def test_outputs_carry_config_seed_version_and_diagnostics(impact):
    r, state, path = impact
    from breakups import __version__

    snap = read_snapshot(path)
    assert snap.time == pytest.approx(T_END)
    assert snap.seed == 7 and snap.version == __version__
    assert snap.config == r.config
    np.testing.assert_array_equal(snap.state.x, state.x)
    np.testing.assert_array_equal(snap.state.damage, state.damage)
    assert set(snap.diagnostics) >= {"t", "dt", "criterion", "particle", "kinetic_energy",
                                     "internal_energy", "momentum", "angular_momentum", "mass"}
    assert len(snap.diagnostics["t"]) == r.solver.step_count + 1
    assert not path.with_name("impact.checkpoint.h5").exists()
    # every step recorded its limiting criterion and particle
    assert np.all(snap.diagnostics["particle"][1:] >= -1)
    # a finished run resumed is returned as it is
    again = run(r.config, progress=False, snapshot_path=path, resume=True)
    np.testing.assert_array_equal(again.x, state.x)


def test_interrupted_run_resumes_to_the_same_state(impact, tmp_path):
    r, state, _ = impact
    path = tmp_path / "resumed.h5"
    first = FragmentationRun(_config(), snapshot_path=path)
    first.run(progress=False, max_steps=40)
    assert not first.finished and path.with_name("resumed.checkpoint.h5").exists()
    second = FragmentationRun(_config(), snapshot_path=path, resume=True)
    assert second.resumed_from is not None and second.solver.step_count == 40
    final = second.run(progress=False)
    np.testing.assert_array_equal(final.x, state.x)       # bit for bit
    np.testing.assert_array_equal(final.S, state.S)


def test_resume_refuses_a_different_configuration(tmp_path):
    path = tmp_path / "other.h5"
    FragmentationRun(_config(), snapshot_path=path).run(progress=False, max_steps=2)
    with pytest.raises(ValueError, match="different configuration"):
        FragmentationRun(_config().replace(seed=8), snapshot_path=path, resume=True)


class Blowup:
    """Puts a NaN into one particle's acceleration from the 5th evaluation on."""

    def __init__(self):
        self.calls = 0

    def add_acceleration(self, x, m, h, acc):
        self.calls += 1
        if self.calls >= 5:
            acc[3, 1] = np.nan

    def potential_energy(self, x, m, h):
        return 0.0


def test_a_diverging_run_stops_with_a_diagnosis_and_leaves_the_last_good_state(tmp_path):
    path = tmp_path / "bad.h5"
    r = FragmentationRun(_config(), snapshot_path=path, accelerations=[Blowup()])
    with pytest.raises(SimulationError) as err:
        r.run(progress=False)
    msg = str(err.value)
    assert "acceleration" in msg and "t = " in msg and "limited by" in msg and "particle" in msg
    # the hook sees the solver's (spatially sorted) order; the message names the original index
    assert err.value.quantity == "acceleration" and 0 <= err.value.particle < r.solver.n
    ckpt = read_snapshot(path.with_name("bad.checkpoint.h5"))
    assert np.all(np.isfinite(ckpt.state.v)) and ckpt.time == pytest.approx(err.value.t)


def test_a_damaged_starting_state_keeps_its_damage():
    # e.g. a run restarted from a snapshot: the activated-fraction cap must not erase D
    from sph.fragmentation.runner import prepare
    from sph.fragmentation.integrator import Solver

    cfg = _config()
    state, flaws, _ = prepare(cfg)
    state.damage[:] = 0.5
    s = Solver(state, cfg.material, cfg.physics, cfg.numerics, flaws=flaws)
    np.testing.assert_allclose(s.state().damage, 0.5, rtol=1e-12)
