"""``breakups sweep``: grid files, the local process pool, dask.distributed, worker deaths,
failing runs and resumed sweeps, on tiny real impacts (250 target and 105 impactor SPH particles to 0.5 s)."""
from __future__ import annotations

import json
import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import sph.sweep
from sph.sweep import COLUMNS, SweepGrid, read_summary, sweep

TINY = """
[grid]
d_pb = 10
d_proj = [2.0, 1.5]
v_imp = [5]
phi = [30, 45]
[run]
n_target = 250
n_impactor = 100
t_handoff = 0.5
n_steps = 2000
seed = 1
"""
NAMES = ["d2_v5_phi30", "d2_v5_phi45", "d1.5_v5_phi30", "d1.5_v5_phi45"]


def tiny_grid(tmp_path) -> Path:
    path = tmp_path / "grid.toml"
    path.write_text(TINY)
    return path


def info(out, name) -> dict:
    return json.loads((out / "runs" / name / "sweep.json").read_text())


def starts(out, name) -> int:
    """How often the run's stages were started (its log.txt is appended to by every attempt)."""
    return (out / "runs" / name / "log.txt").read_text().count("[1/4] fragment")


def kill_mid_run(out, kill, timeout=300.0):
    """Once summary.csv shows a run done (it is rewritten after every run) and another run is
    running, ``kill(pid)`` the worker running it.
    Returns (tokens of the runs done before the kill, name of the killed run, its pid)."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        if (out / "summary.csv").exists():
            s = read_summary(out / "summary.csv")
            done = {n: info(out, n)["token"] for n in s["name"][s["status"] == "done"]}
            running = [(p.parent.name, st["pid"]) for p in (out / "runs").glob("*/sweep.json")
                       if (st := json.loads(p.read_text()))["status"] == "running"]
            if done and running:
                name, pid = running[0]
                kill(pid)
                return done, name, pid
        time.sleep(0.02)
    raise AssertionError("no moment with one run done and another running")


# ---------------------------------------------------------------------------------------------
# grid files


def test_grid_file_and_its_errors(tmp_path):
    grid = SweepGrid.from_toml(tiny_grid(tmp_path))
    runs = grid.runs()
    assert [r.name for r in runs] == NAMES
    r = runs[1]
    assert r.scene["d_proj"] == 2000.0 and r.scene["v_imp"] == 5000.0 and r.scene["phi"] == 45.0
    sc = r.config.fragmentation.scene
    assert (sc.n_target, sc.n_impactor, r.config.fragmentation.seed, r.config.fragmentation.t_handoff) == (250, 100, 1, 0.5)
    assert r.config.reaccumulation.n_steps == 2000 and r.config.reaccumulation.dt_max == 50.0  # fast preset
    assert r.scene["q_eff_ratio"] < r.scene["q_ratio"]  # oblique at 45 deg: part of the projectile misses
    # the grid file it writes reads back to the same runs
    back = tmp_path / "back.toml"
    back.write_text(grid.to_toml())
    again = SweepGrid.from_toml(back).runs()
    assert [(a.name, a.config.to_dict()) for a in again] == [(a.name, a.config.to_dict()) for a in runs]

    odd = SweepGrid(d_pb=10e3, d_proj=[1001.0, 1003.0], v_imp=[3e3], phi=[45.0], n_target=1000)  # 1.001 km * 1e3
    back.write_text(odd.to_toml())                                         # is 1000.9999999999999 m
    assert [r.config.to_dict() for r in SweepGrid.from_toml(back).runs()] == [r.config.to_dict() for r in odd.runs()]

    paper = SweepGrid.paper(n_target=1000).runs()
    assert len(paper) == 125 and len({r.name for r in paper}) == 125
    d = sorted({r.scene["d_proj"] for r in paper})
    assert d == [293.0, 464.0, 736.0, 1166.0, 1848.0]  # five logarithmic steps, as in Section 3
    assert sorted({r.scene["v_imp"] for r in paper}) == [3e3, 4e3, 5e3, 6e3, 7e3]

    def err(text, match, **kw):
        p = tmp_path / "bad.toml"
        p.write_text(text)
        with pytest.raises(ValueError, match=match) as exc:
            SweepGrid.from_toml(p, **kw)
        assert str(p) in str(exc.value) and "\n" not in str(exc.value)

    err(TINY.replace("phi = [30, 45]", "phi = [30, 45]\nspeed = [3]"), r"unknown key\(s\) speed in \[grid\]")
    err(TINY.replace("seed = 1", "seed = 1\nn_particles = 9"), r"unknown key\(s\) n_particles in \[run\]")
    err(TINY + "\n[extra]\na = 1\n", r"unknown key\(s\) extra in the grid file")
    err(TINY.replace("d_proj = [2.0, 1.5]", "d_proj = [2.0]\nq_ratio = [1]"), "exactly one of d_proj")
    err(TINY.replace("phi = [30, 45]", "phi = [30, 90]"), r"phi must be in \[0, 90\)")
    err(TINY.replace("v_imp = [5]", "v_imp = [5, 5]"), "v_imp must not repeat")
    err(TINY.replace("v_imp = [5]", "v_imp = 5"), r"\[grid\] v_imp must be a list of numbers")
    err(TINY.replace("v_imp = [5]\n", ""), r"\[grid\] needs v_imp")
    err(TINY.replace("n_target = 250", "n_target = 2.5e2"), r"\[run\] n_target must be an integer")
    err(TINY.replace("seed = 1", 'seed = 1\npreset = "quick"'), "preset must be one of fast, paper")
    err(TINY.replace("seed = 1", 'seed = 1\ncollision_model = "stick"'), "collision_model")
    bouncy = tmp_path / "bouncy.toml"
    bouncy.write_text(TINY.replace("seed = 1", 'seed = 1\ncollision_model = "merge_or_bounce"\ncontact_rule = "approaching"'))
    cfg = SweepGrid.from_toml(bouncy).runs()[0].config
    assert cfg.reaccumulation.collision_model == "merge_or_bounce"
    assert cfg.handoff.contact_rule == cfg.reaccumulation.contact_rule == "approaching"
    err(TINY.replace("d_proj = [2.0, 1.5]", "d_proj = [12.0]"), "d_proj = 12000.*d_proj must be in")
    err(TINY.replace("d_proj = [2.0, 1.5]", "q_eff_ratio = [1e5]"), "q_eff_ratio = 100000, v_imp = 5000.*larger than the target")
    err(TINY, "either a \\[grid\\] table or --paper-grid", paper_grid=True)
    err("[grid\n", "not valid TOML")
    run_only = tmp_path / "run_only.toml"
    run_only.write_text("[run]\nn_target = 2000\nseed = 3\n")
    paper_run = SweepGrid.from_toml(run_only, paper_grid=True).runs()
    assert [r.name for r in paper_run] == [r.name for r in paper]
    assert paper_run[0].config.fragmentation.scene.n_target == 2000 and paper_run[0].config.fragmentation.seed == 3
    from breakups.cli import main

    assert main(["sweep", "-o", str(tmp_path / "x")]) == 2 and not (tmp_path / "x").exists()  # no grid given


# ---------------------------------------------------------------------------------------------
# the local process pool


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory):
    """The tiny grid on the local pool (2 workers) through the command line, with one run whose
    directory holds another configuration (it must fail and the others finish) and one worker
    killed mid-run (its run must be finished in a new pool)."""
    from breakups.cli import main
    from sph.pipeline import ImpactConfig

    tmp = tmp_path_factory.mktemp("local")
    grid_path, out = tiny_grid(tmp), tmp / "sweep"
    bad = out / "runs" / NAMES[2]
    bad.mkdir(parents=True)
    other = SweepGrid.from_toml(grid_path).runs()[0].config  # another scene's configuration
    (bad / "config.toml").write_text(other.to_toml())
    box = {}
    th = threading.Thread(target=lambda: box.setdefault("code", main(
        ["sweep", str(grid_path), "-o", str(out), "--workers", "2", "--resume", "--no-progress"])))
    th.start()
    box["kill"] = kill_mid_run(out, lambda pid: os.kill(pid, signal.SIGKILL))
    th.join(600)
    assert not th.is_alive()
    assert ImpactConfig.from_toml(bad / "config.toml").to_dict() == other.to_dict()  # not overwritten
    return grid_path, out, box


def test_local_pool_records_a_failing_run_and_survives_a_killed_worker(local_sweep):
    grid_path, out, box = local_sweep
    assert box["code"] == 1  # one run failed
    s = read_summary(out / "summary.csv")
    assert list(s["name"]) == NAMES
    assert list(s["status"]) == ["done", "done", "failed", "done"]
    assert "different configuration" in s["diagnosis"][2] and "\n" not in s["diagnosis"][2]
    assert "Traceback" in info(out, NAMES[2])["traceback"]
    ok = s["status"] == "done"
    assert np.all(s["m_lf"][ok] > 0) and np.all(s["n_fragments"][ok] > 10) and np.all(s["wall_s"][ok] > 0)
    assert np.isnan(s["m_lr"][2]) and s["n_fragments"][2] == 0
    assert np.allclose(s["d_proj"], [2000, 2000, 1500, 1500]) and np.allclose(s["phi"], [30, 45, 30, 45])
    for n in np.array(NAMES)[ok]:
        assert (out / "runs" / n / "catalog.h5").is_file()
        assert info(out, n)["threads"] == max(1, len(os.sched_getaffinity(0)) // 2)  # 2 workers share the cores
        assert "fewer than the paper's" not in (out / "runs" / n / "log.txt").read_text()  # n_impactor = 100
    # the killed worker: runs done before it are untouched, its run was finished by another process
    done_before, killed, pid = box["kill"]
    for n, token in done_before.items():
        assert info(out, n)["token"] == token
    if killed != NAMES[2]:
        assert info(out, killed)["status"] == "done" and info(out, killed)["pid"] != pid
        assert starts(out, killed) == 2  # interrupted, then run to the end in a new pool
    header = (out / "summary.csv").read_text().splitlines()
    assert header[0].startswith("# asteroid-breakups ") and "seed 1" in header[0]
    assert header[2].split(",") == [f"{k} [{u}]" if u else k for k, u in COLUMNS.items()]
    assert "d_pb [m]" in header[2] and "v_imp [m/s]" in header[2] and "wall_s [s]" in header[2]


def test_second_invocation_does_no_work(local_sweep, monkeypatch, capsys):
    from breakups.cli import main

    grid_path, out, _ = local_sweep
    # without --resume an output directory with runs is refused
    assert main(["sweep", str(grid_path), "-o", str(out), "--no-progress"]) == 2
    assert "--resume" in capsys.readouterr().err
    # the failed run is retried once its directory is cleared; a run interrupted before its
    # catalog continues from its stage products ...
    for p in (out / "runs" / NAMES[2]).iterdir():
        p.unlink()
    cut = out / "runs" / NAMES[3]
    n_before = read_summary(out / "summary.csv")["n_fragments"][3]
    status = json.loads((cut / "run.json").read_text())
    status["stages"]["catalog"] = False
    (cut / "run.json").write_text(json.dumps(status))
    (cut / "catalog.h5").unlink()
    stamps = {n: (out / "runs" / n / "catalog.h5").stat().st_mtime_ns for n in NAMES[:2]}
    res = sweep(grid_path, out, workers=2, resume=True, progress=False)
    assert res.skipped == 2 and res.count("done") == 4
    assert {n: (out / "runs" / n / "catalog.h5").stat().st_mtime_ns for n in stamps} == stamps
    log = (cut / "log.txt").read_text()
    assert all(f"[{k}/4] {stage}: reusing" in log for k, stage in ((1, "fragment"), (2, "hand-off"), (3, "reaccumulate")))
    assert res.rows[3]["n_fragments"] == n_before  # the same catalog again
    # ... and then nothing is left to do: no engine is even started
    before = (out / "summary.csv").read_text()

    class NoWork:
        def __init__(self, *a):
            raise AssertionError("a finished sweep started workers")

    monkeypatch.setattr(sph.sweep, "_LocalPool", NoWork)
    assert main(["sweep", str(grid_path), "-o", str(out), "--resume", "--no-progress"]) == 0
    assert "4 of 4 runs done (4 already finished), 0 failed" in capsys.readouterr().out
    assert (out / "summary.csv").read_text() == before
    assert all(info(out, n)["status"] == "done" for n in NAMES)


def test_sweep_draws_the_papers_figures(local_sweep, shared_data, capsys):
    """After the runs: fig4.png and one fig1 per angle; --plot-only redraws them with the paper's
    digitised points and the Durda et al. (2007) SFDs of the reference data."""
    from breakups.cli import main
    from fits.derive import grid_sfds, plot_grid_sfds

    _, out, _ = local_sweep
    for name in ("fig4.png", "fig1_phi30.png", "fig1_phi45.png"):
        assert (out / name).stat().st_size > 10_000
    runs = grid_sfds(out, phi=45)
    assert [r["name"] for r in runs] == [NAMES[1], NAMES[3]] or [r["name"] for r in runs] == [NAMES[1]]
    for r in runs:  # N(>=D) of the catalog, largest body first
        assert r["number"][0] == 1 and np.all(np.diff(r["diameter"]) <= 0) and r["number"][-1] == r["n_fragments"]
    with pytest.raises(ValueError, match="no finished run at phi = 60"):
        plot_grid_sfds(out, out / "x.png", phi=60)
    reference = shared_data("durda2007_sfd/Basalt_5_45_2.2.sfd").parents[1]
    shared_data("sevecek2017_Fig4_Mlr.dat")
    stamp = (out / "summary.csv").stat().st_mtime_ns
    assert main(["sweep", "-o", str(out), "--plot-only", "--reference-data", str(reference)]) == 0
    printed = capsys.readouterr().out
    assert "distance of our m_lr to the paper's digitised points" in printed and "fig1_phi45.png" in printed
    assert (out / "summary.csv").stat().st_mtime_ns == stamp  # nothing run, nothing rewritten
    assert main(["sweep", "-o", str(out / "none"), "--plot-only"]) == 2
    assert "not a sweep directory" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------
# dask.distributed


@pytest.fixture
def cluster():
    distributed = pytest.importorskip("distributed", reason="the Dask tests need dask.distributed "
                                      "(pip install -e '.[distributed]' or '.[test]')")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as c, distributed.Client(c) as client:
        yield c, client


def test_dask_local_cluster_sweep_matches_the_local_pool(cluster, local_sweep, tmp_path):
    _, client = cluster
    grid_path, local_out, _ = local_sweep
    res = sweep(grid_path, tmp_path / "dask", scheduler=client, progress=False)
    assert [r["status"] for r in res.rows] == ["done"] * 4 and res.skipped == 0
    pids = {info(tmp_path / "dask", n)["pid"] for n in NAMES}
    assert len(pids) == 2 and os.getpid() not in pids  # both worker processes, not the client
    a, b = read_summary(tmp_path / "dask" / "summary.csv"), read_summary(local_out / "summary.csv")
    both = b["status"] == "done"
    assert both.sum() >= 3
    for k in ("d_proj", "q_eff_ratio", "m_lr", "m_lf", "n_fragments"):  # one scene, one result
        assert np.array_equal(a[k][both], b[k][both], equal_nan=True), k


def test_dask_worker_killed_mid_sweep(cluster, tmp_path):
    c, client = cluster
    out = tmp_path / "dask"
    box = {}
    th = threading.Thread(target=lambda: box.setdefault("res", sweep(tiny_grid(tmp_path), out, scheduler=client,
                                                                    progress=False)))
    th.start()

    def kill(pid):  # a node lost: its nanny must not restart it
        nanny = next(n for n in c.workers.values() if n.pid == pid)
        nanny.close_gracefully()
        os.kill(pid, signal.SIGKILL)

    done_before, killed, pid = kill_mid_run(out, kill)
    th.join(600)
    assert not th.is_alive()
    res = box["res"]
    assert [r["status"] for r in res.rows] == ["done"] * 4
    assert read_summary(out / "summary.csv")["status"].tolist() == ["done"] * 4
    for n, token in done_before.items():  # no finished run lost or run again
        assert info(out, n)["token"] == token
    survivor = info(out, killed)["pid"]
    assert survivor != pid and starts(out, killed) == 2  # rescheduled on the survivor
    assert len(client.scheduler_info()["workers"]) == 1
    after = [n for n in NAMES if n not in done_before]
    assert all(info(out, n)["pid"] == survivor for n in after)
