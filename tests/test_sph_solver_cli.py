from breakups.cli import main
from sph.fragmentation.snapshots import read_snapshot


def test_breakups_sph_runs_a_small_scene_and_writes_its_config(tmp_path, capsys):
    out = tmp_path / "run.h5"
    rc = main(["sph", "--d-proj", "1", "--n-target", "300", "--t-handoff", "0.01",
               "--seed", "5", "-o", str(out)])
    assert rc == 0
    snap = read_snapshot(out)
    assert snap.time == 0.01 and snap.seed == 5
    assert snap.config.scene.n_target == 300 and snap.config.scene.d_proj == 1000.0
    err = capsys.readouterr().err
    assert "steps" in err and "energy error" in err and "limited by" in err
    assert "\r" not in err and "\nsph: 100% 0.01/0.01 s [" in err and " s/s, " in err  # log-file progress


def test_bad_scene_is_rejected_before_any_work(tmp_path, capsys):
    rc = main(["sph", "--phi", "95", "--n-target", "300", "-o", str(tmp_path / "x.h5")])
    assert rc == 2
    assert "scene.phi must be in [0, 90)" in capsys.readouterr().err
    assert not (tmp_path / "x.h5").exists()


def test_write_config(tmp_path):
    path = tmp_path / "c.toml"
    assert main(["sph", "--q-ratio", "2", "--v-imp", "3", "--write-config", str(path)]) == 0
    assert "q_ratio = 2.0" in path.read_text() and "v_imp = 3000.0" in path.read_text()
