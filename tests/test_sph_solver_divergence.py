"""A forced divergence in a tiny impact (issue 12, item 6): the run stops in the step where the
value breaks, the diagnosis names time, particle, quantity and criterion, and the last good
snapshot and checkpoint stay readable (and resumable)."""
import numpy as np
import pytest

from sph.fragmentation.config import FragmentationConfig, Numerics, Scene
from sph.fragmentation.runner import FragmentationRun
from sph.fragmentation.integrator import SimulationError
from sph.fragmentation.snapshots import read_snapshot

OUT = 0.005          # an output time before the divergence [s]


def _config(**kw):
    kw.setdefault("output_times", (OUT,))
    return FragmentationConfig(scene=Scene(d_proj=1e3, n_target=500), t_handoff=0.25, seed=7, **kw)


class Inject:
    """From the ``at``-th evaluation on (the first is the initial state's, so ``at`` = 5 is the
    4th step's), break the particle farthest along +x (a far-side particle the impact leaves
    alone): a NaN in its predicted position, or an absurd acceleration of 1e30 m/s^2."""

    def __init__(self, kind, at=5):
        self.kind, self.at, self.calls = kind, at, 0

    def add_acceleration(self, x, m, h, acc):
        self.calls += 1
        if self.calls == self.at:
            i = int(np.argmax(x[:, 0]))
            if self.kind == "nan":
                x[i, 1] = np.nan
            else:
                acc[i, 0] = 1e30

    def potential_energy(self, x, m, h):
        return 0.0


def _stopped(tmp_path, kind):
    path = tmp_path / f"{kind}.h5"
    r = FragmentationRun(_config(), snapshot_path=path, accelerations=[Inject(kind)])
    with pytest.raises(SimulationError) as err:
        r.run(progress=False)
    return r, path, err.value


def _last_good_files_are_readable(r, path, err):
    ckpt = read_snapshot(path.with_name(f"{path.stem}.checkpoint.h5"))
    st = ckpt.state
    assert ckpt.time == pytest.approx(err.t, rel=1e-15) and ckpt.checkpoint["step_count"] == 3
    assert all(np.all(np.isfinite(a)) for a in (st.x, st.v, st.u, st.rho, st.h, st.S))
    assert len(ckpt.checkpoint["history"]["t"]) == 4            # the initial record and three steps, no more
    snap = read_snapshot(r.paths.snapshot(OUT))
    assert snap.time == pytest.approx(OUT) and np.all(np.isfinite(snap.state.v))
    # the checkpoint continues the run (without the fault)
    again = FragmentationRun(_config(), snapshot_path=path, resume=True)
    assert again.resumed_from == path.with_name(f"{path.stem}.checkpoint.h5") and again.solver.t == err.t
    again.run(progress=False, max_steps=2)
    assert again.solver.step_count == 5 and again.solver.first_bad() is None
    return st


def test_a_nan_in_one_particle_stops_that_step_and_keeps_the_last_good_files(tmp_path):
    r, path, err = _stopped(tmp_path, "nan")
    assert r.solver.step_count == 3                              # stopped in the 4th step, nothing accepted
    msg = str(err)
    assert "\n" not in msg and f"t = {err.t:.6g} s" in msg and "step 4" in msg
    assert "non-finite or non-physical position" in msg and f"particle {err.particle} " in msg
    assert err.quantity == "position" and f"limited by '{err.criterion}'" in msg
    st = _last_good_files_are_readable(r, path, err)
    assert err.particle == int(np.argmax(st.x[:, 0]))           # the particle broken, original index


def test_an_absurd_velocity_trips_the_energy_criterion_and_names_the_particle(tmp_path):
    r, path, err = _stopped(tmp_path, "kick")
    assert r.solver.step_count == 3
    msg = str(err)
    assert err.quantity == "total energy" and "exceeds energy_limit = 0.5" in msg and "step 4" in msg
    st = _last_good_files_are_readable(r, path, err)
    assert err.particle == int(np.argmax(st.x[:, 0])) and f"particle {err.particle} " in msg


def test_a_state_broken_between_steps_does_not_overwrite_the_good_checkpoint(tmp_path):
    path = tmp_path / "between.h5"
    r = FragmentationRun(_config(), snapshot_path=path)
    r.run(progress=False, max_steps=3)                           # stops early: a good checkpoint
    ckpt_path = path.with_name("between.checkpoint.h5")
    t_good = read_snapshot(ckpt_path).time
    r.solver._a["u"][7] = np.inf                                 # e.g. a hook writing between steps
    with pytest.raises(SimulationError) as err:
        r.run(progress=False)
    msg = str(err.value)
    assert err.value.quantity == "energy" and "state before the step" in msg and r.solver.step_count == 3
    assert err.value.particle == int(r.solver._a["pid"][7]) and f"{ckpt_path} keeps the last checkpoint" in msg
    back = read_snapshot(ckpt_path)
    assert back.time == t_good and np.all(np.isfinite(back.state.u))


def test_a_runaway_step_names_the_criterion_and_its_particle(tmp_path):
    cfg = _config(numerics=Numerics(dt_min=0.05, dt_max=0.1), output_times=())   # far above the ~1e-3 s step
    r = FragmentationRun(cfg)
    with pytest.raises(SimulationError) as err:
        r.run(progress=False)
    e = err.value
    assert r.solver.step_count == 0 and e.quantity == f"time step ({e.criterion} criterion)"
    assert "below dt_min = 0.05 s" in str(e) and 0 <= e.particle < r.solver.n
    assert f"at particle {e.particle}" in str(e) and f"in particle {e.particle} " in str(e)
