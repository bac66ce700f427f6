"""``breakups invert``: printed result, PNG and JSON, clear errors."""
import json

import pytest

from breakups.cli import main

FLORA = "boulder/test_flora_8_Flora_family.dat_hc"


def test_invert_flora_prints_the_result_and_writes_a_png(shared_data, tmp_path, capsys):
    png, js = tmp_path / "flora.png", tmp_path / "flora.json"
    rc = main(["invert", str(shared_data(FLORA)), "--library", str(shared_data("durda2007_sfd")),
               "--completeness", "10", "--bootstrap", "40", "--plot", str(png), "--json", str(js), "--top", "3"])
    out = capsys.readouterr().out
    assert rc == 0
    assert "D_pb =" in out and "68 % interval" in out and "(bootstrap)" in out
    assert out.count("Basalt_") >= 3
    assert png.read_bytes()[:4] == b"\x89PNG"
    data = json.loads(js.read_text())
    assert data["method"] == "scaling" and len(data["ranked"]) == 150
    assert data["inputs"]["completeness_m"] == 10e3


def test_invert_with_a_relation_and_the_poisson_likelihood(shared_data, tmp_path, capsys):
    rc = main(["invert", str(shared_data(FLORA)), "--library", "morbidelli2009", "--completeness", "10",
               "--method", "poisson", "--bootstrap", "0", "--plot", "", "--top", "2"])
    out = capsys.readouterr().out
    assert rc == 0 and "relation morbidelli2009" in out and "(profile)" in out


def test_invert_errors_are_clear(shared_data, capsys):
    rc = main(["invert", str(shared_data(FLORA)), "--library", str(shared_data("durda2007_sfd")),
               "--completeness", "200", "--plot", ""])
    assert rc == 2
    assert "completeness = 200 km is above the largest observed member (138.31 km)" in capsys.readouterr().err
    rc = main(["invert", str(shared_data(FLORA)), "--library", "no_such_relation", "--completeness", "10",
               "--plot", ""])
    assert rc == 2 and "neither a folder of simulated SFDs nor a relation name" in capsys.readouterr().err
    rc = main(["invert", str(shared_data("nesvorny2015_members_karin_veritas_datura_koronis.csv")),
               "--library", str(shared_data("durda2007_sfd")), "--completeness", "2", "--family", "Karin",
               "--albedo", "0.21", "--plot", ""])
    assert rc == 2 and "no absolute magnitudes H" in capsys.readouterr().err
    rc = main(["invert", str(shared_data(FLORA)), "--library", "morbidelli2009", "--completeness", "10",
               "--plot", "fit.jpeg"])
    assert rc == 2 and "'.jpeg'" in capsys.readouterr().err  # before the fits
    with pytest.raises(SystemExit):
        main(["invert", str(shared_data(FLORA)), "--completeness", "10"])  # --library is required
