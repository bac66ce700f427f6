"""The impact pipeline and ``breakups impact``: stages, resume after a kill, configuration,
and an end-to-end tiny impact through the real SPH solver."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import sph
from sph.pipeline import ImpactConfig, fast_reaccumulation, run_impact
from sph.synthetic import synthetic_breakup

SRC = Path(__file__).resolve().parents[1] / "src"
FRAGMENT_ARRAYS = ("mass", "diameter", "position", "velocity", "n_particles", "n_impactor_particles", "escaped")


def quiet(msg):
    pass


def test_pipeline_from_a_given_state(tmp_path):
    st = synthetic_breakup(1200, "cratering", seed=3, impactor_particles=10)
    cfg = ImpactConfig(reaccumulation=fast_reaccumulation(n_steps=2000))
    run = run_impact(cfg, tmp_path / "r", state=st, progress=False, log=quiet)
    d = tmp_path / "r"
    for name in ("config.toml", "run.json", "impact.h5", "handoff.h5", "reaccumulation.h5", "catalog.h5",
                 "catalog_sfd.png", "catalog_speeds.png", "catalog_angles.png"):
        assert (d / name).is_file(), name
    status = json.loads((d / "run.json").read_text())
    assert set(status["timings"]) == {"fragment", "handoff", "reaccumulate", "catalog"}
    assert status["info"]["fragment"]["source"] == "given"
    cat = sph.read_catalog(d / "catalog.h5")
    assert cat.mass.sum() == pytest.approx(st.m.sum(), rel=1e-13)
    assert set(cat.meta["timings"]) == set(status["timings"])
    assert cat.config["reaccumulation"]["dt_max"] == 50.0
    assert cat.largest_remnant_exists and cat.largest_remnant_fraction > 0.9
    assert "M_lr/M_pb" in run.summary() and "wall time per stage" in run.summary()
    # a second call with resume reuses every stage
    again = run_impact(cfg, d, resume=True, state=st, progress=False, log=quiet)
    assert np.array_equal(again.catalog.mass, cat.mass)


def test_configuration_round_trip_and_resume_guard(tmp_path):
    from sph.fragmentation.config import FragmentationConfig, Scene

    cfg = ImpactConfig(fragmentation=FragmentationConfig(scene=Scene(d_proj=800.0, n_target=500), seed=7),
                       reaccumulation=fast_reaccumulation(n_steps=123, ballistic_factor=float("inf")))
    back = ImpactConfig.from_toml(cfg.to_toml())
    assert back.to_dict() == cfg.to_dict()
    assert back.reaccumulation == cfg.reaccumulation and back.fragmentation.seed == 7
    st = synthetic_breakup(600, "cratering", seed=1)
    run_impact(ImpactConfig(reaccumulation=fast_reaccumulation(n_steps=100)), tmp_path, state=st,
               progress=False, log=quiet)
    with pytest.raises(ValueError, match="different configuration"):
        run_impact(ImpactConfig(reaccumulation=fast_reaccumulation(n_steps=101)), tmp_path, state=st,
                   resume=True, progress=False, log=quiet)
    with pytest.raises(ValueError, match="contact rule"):
        ImpactConfig(reaccumulation=fast_reaccumulation(contact_rule="overlap"))


KILL_SCRIPT = textwrap.dedent("""
    import sys, time
    from sph.reaccumulation.nbody import Reaccumulation
    from sph.pipeline import ImpactConfig, fast_reaccumulation, run_impact
    from sph.synthetic import synthetic_breakup
    if sys.argv[2:] == ["slow"]:  # the run to be killed: slowed (not changed) so the kill lands mid-run
        check = Reaccumulation._check
        Reaccumulation._check = lambda self: (time.sleep(0.01), check(self))[1]
    st = synthetic_breakup(2500, "catastrophic", seed=5, impactor_particles=10)
    cfg = ImpactConfig(reaccumulation=fast_reaccumulation(n_steps=6000, checkpoint_interval=0.05,
                                                          quiet_time=None))
    run_impact(cfg, sys.argv[1], state=st, resume=sys.argv[2:] == ["resume"], progress=False, log=lambda m: None)
""")


@pytest.mark.slow
def test_killed_and_resumed_run_gives_the_same_catalog(tmp_path):
    script = tmp_path / "run.py"
    script.write_text(KILL_SCRIPT)
    env = dict(os.environ, PYTHONPATH=str(SRC))
    ref = subprocess.run([sys.executable, str(script), str(tmp_path / "ref")], env=env, capture_output=True,
                         text=True, timeout=600)
    assert ref.returncode == 0, ref.stderr
    # the same run, killed (SIGKILL) once the reaccumulation has checkpointed, then resumed
    d = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, str(script), str(d), "slow"], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    import h5py

    deadline = time.time() + 300
    step = 0
    while time.time() < deadline and proc.poll() is None:
        ck = d / "reaccumulation.checkpoint.h5"
        if ck.exists():
            try:
                with h5py.File(ck, "r") as f:
                    step = int(f.attrs["step"])
            except OSError:
                step = 0
            if step >= 500:
                break
        time.sleep(0.05)
    assert proc.poll() is None, "the run finished before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not (d / "catalog.h5").exists() and step >= 500
    res = subprocess.run([sys.executable, str(script), str(d), "resume"], env=env, capture_output=True, text=True,
                         timeout=600)
    assert res.returncode == 0, res.stderr
    a, b = sph.read_catalog(tmp_path / "ref" / "catalog.h5"), sph.read_catalog(d / "catalog.h5")
    for k in FRAGMENT_ARRAYS:
        assert np.array_equal(getattr(a, k), getattr(b, k)), k
    assert a.tables["merges"]["t"].size == b.tables["merges"]["t"].size > 0


def test_cli_impact_from_a_state(tmp_path, capsys):
    from breakups.cli import main
    from sph.fragmentation.snapshots import write_snapshot

    st = synthetic_breakup(800, "cratering", seed=2)
    snap = write_snapshot(tmp_path / "state.h5", st)
    code = main(["impact", "--from-state", str(snap), "-o", str(tmp_path / "out"), "--n-steps", "300",
                 "--contact-rule", "approaching", "--collision-model", "merge_or_bounce", "--no-progress"])
    out = capsys.readouterr().out
    assert code == 0
    for key in ("M_lr/M_pb", "M_lf/M_pb", "q ", "fragments", "wall time per stage"):
        assert key in out
    assert (tmp_path / "out" / "catalog.h5").exists()
    cfg = ImpactConfig.from_toml(tmp_path / "out" / "config.toml")
    assert cfg.reaccumulation.n_steps == 300 and cfg.fragmentation is None
    assert cfg.handoff.contact_rule == cfg.reaccumulation.contact_rule == "approaching"  # both stages
    assert cfg.reaccumulation.collision_model == "merge_or_bounce"
    with pytest.raises(SystemExit):
        main(["impact", "--d-proj", "1", "--q-ratio", "2"])


def test_end_to_end_tiny_impact_with_the_sph_solver(tmp_path):
    """A real (tiny) impact: SPH fragmentation, hand-off, reaccumulation, catalog."""
    from sph.fragmentation.config import FragmentationConfig, Scene

    frag = FragmentationConfig(scene=Scene(D_pb=10e3, d_proj=2000.0, v_imp=5e3, phi=30.0, n_target=250,
                                           n_impactor=100), t_handoff=1.0, output_times=(0.8,))
    cfg = ImpactConfig(fragmentation=frag, reaccumulation=fast_reaccumulation(n_steps=2000))
    with pytest.warns(sph.handoff.spheres.HandoffWarning):  # 1 s is too early to hand off: it says so
        run = run_impact(cfg, tmp_path, progress=False, log=quiet)
    from sph.fragmentation.snapshots import read_snapshot

    state = read_snapshot(tmp_path / "impact.h5", groups=False).state
    assert state.t == pytest.approx(1.0)
    cat = run.catalog
    vap = cat.tables["vapour"]
    assert cat.n_particles.sum() + vap["index"].size == state.n
    assert cat.mass.sum() + cat.vapour_mass == pytest.approx(state.m.sum(), rel=1e-12)
    n_imp = int(np.count_nonzero(state.body == 1))
    assert cat.n_impactor_particles.sum() + np.count_nonzero(vap["body"] == 1) == n_imp > 0
    conds = {c.name: c for c in run.handoff.conditions}
    assert conds["sound crossing"].satisfied is False
    assert (tmp_path / "impact_snapshots").is_dir() and run.timings["fragment"] > 0
