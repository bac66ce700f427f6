"""The ``breakups`` command line: --version, --help and ``breakups relations``."""
import os
import subprocess
import sys

import numpy as np
import pytest

import fits
from breakups import __version__
from breakups.cli import main


def test_version_and_help(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert __version__ in capsys.readouterr().out
    assert main([]) == 0
    assert "relations" in capsys.readouterr().out


def test_relations_table_and_plot(tmp_path, capsys):
    png, csv = tmp_path / "rel.png", tmp_path / "rel.csv"
    assert main(["relations", "--plot", str(png), "--csv", str(csv)]) == 0
    out = capsys.readouterr().out
    assert png.stat().st_size > 10_000
    first = csv.read_text().splitlines()[0]
    assert first.startswith(f"# breakups {__version__} relations: relation=") and "D_pb_km=10" in first
    table = np.loadtxt(csv, delimiter=",", skiprows=2)
    assert not list(tmp_path.glob(".*"))  # no temporary files left behind
    assert table.shape == (125, 8)
    d, v, phi, xq, xe, lr, lf, q = table[37]
    rel = fits.relations.get("sevecek2017")
    assert xq == pytest.approx(fits.impact_energy(1e4, d * 1e3, v * 1e3) / fits.qd_star(1e4), rel=1e-9)
    assert xe == pytest.approx(fits.effective_impact_energy(1e4, d * 1e3, v * 1e3, phi) / fits.qd_star(1e4), rel=1e-9)
    assert lr == pytest.approx(rel.largest_remnant(xe, v * 1e3), rel=1e-9)
    assert q == pytest.approx(rel.slope(xe, v * 1e3), rel=1e-9)
    assert len([line for line in out.splitlines() if not line.startswith("#")]) == 126  # header + 125
    assert main(["relations", "--relation", "morbidelli2009", "--plot", str(tmp_path / "m.png")]) == 0


def test_relations_bad_input(capsys):
    assert main(["relations", "--relation", "nope", "--plot", ""]) == 2
    assert "unknown relation 'nope'" in capsys.readouterr().err
    assert main(["relations", "--d-pb", "-3", "--plot", ""]) == 2


def test_relations_plot_format_from_suffix(tmp_path, capsys):
    """--plot writes the format its suffix names; an unknown suffix fails before the table."""
    assert main(["relations", "--plot", str(tmp_path / "rel.pdf")]) == 0
    assert (tmp_path / "rel.pdf").read_bytes()[:4] == b"%PDF"
    capsys.readouterr()
    assert main(["relations", "--plot", str(tmp_path / "rel.jpg")]) == 2
    captured = capsys.readouterr()
    assert "rel.jpg" in captured.err and ".png, .pdf, .svg" in captured.err and "d_proj" not in captured.out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rel.pdf"]


def test_console_entry_point_runs():
    import os
    from pathlib import Path

    import breakups

    env = dict(os.environ, PYTHONPATH=str(Path(breakups.__file__).parents[1]))
    res = subprocess.run([sys.executable, "-m", "breakups.cli", "--help"], capture_output=True, text=True, env=env)
    assert res.returncode == 0 and "relations" in res.stdout


def test_the_command_prefers_openmp_unless_the_user_chose(monkeypatch):
    """breakups.threading_layer: the command puts OpenMP before TBB (numba/numba#10556 hangs at
    exit) in numba's config and in the environment its spawned workers inherit; a user's choice
    is left alone."""
    import numba

    from breakups.threading_layer import prefer_openmp

    before = list(numba.config.THREADING_LAYER_PRIORITY)
    try:
        monkeypatch.delenv("NUMBA_THREADING_LAYER", raising=False)
        monkeypatch.delenv("NUMBA_THREADING_LAYER_PRIORITY", raising=False)
        prefer_openmp()
        assert numba.config.THREADING_LAYER_PRIORITY == ["omp", "tbb", "workqueue"]
        assert os.environ["NUMBA_THREADING_LAYER_PRIORITY"] == "omp tbb workqueue"
        numba.config.THREADING_LAYER_PRIORITY = before
        monkeypatch.setenv("NUMBA_THREADING_LAYER_PRIORITY", "tbb omp workqueue")
        prefer_openmp()
        assert numba.config.THREADING_LAYER_PRIORITY == before
        assert os.environ["NUMBA_THREADING_LAYER_PRIORITY"] == "tbb omp workqueue"
    finally:
        numba.config.THREADING_LAYER_PRIORITY = before
