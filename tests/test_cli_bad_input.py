"""Bad input to every ``breakups`` subcommand and configuration file (issue 12, "Bad input,
everywhere"): zero, negative and NaN sizes, angles outside [0, 90), an unknown relation or
material, truncated or foreign HDF5 and TOML files. Each must end the command with exit code 2
and exactly one line on stderr (no traceback) that names the parameter, its allowed range or
what was expected, and the file; no file that existed before is changed or removed, and none is
added.

The commands run in-process (``breakups.cli.main``), a few also as subprocesses."""
import hashlib
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from breakups.cli import main
from breakups.datafiles import data_path

EVOLVE = """[run]
t_end = "50 Myr"
output_every = "10 Myr"
seeds = [1]
output = ""
[grid]
d_min = "1 m"
d_max = "30 km"
mass_ratio = 2.0
[numerics]
dt_max = "10 Myr"
[fragments]
relation = "morbidelli2009"
[collisions]
p_i = "2.86e-18 km-2 yr-1"
v_imp = 5.77
[[population]]
name = "belt"
density = 2500
qstar = "benz_asphaug_1999"
initial = { power_law = { slope = -2.5, number_at = 1e10, diameter_at = "1 m", d_max = "25 km" } }
"""
GRID = "[grid]\nd_proj = [0.3]\nv_imp = [5]\nphi = [45]\n"
BASALT = "[material]" + data_path("basalt_sevecek2017.toml").read_text().split("[material]")[1].split("[sph]")[0]


def _catalog_file(path):
    from sph.catalog.fragments import Catalog, CatalogSettings

    mass = np.array([1e12, 1e10, 1e9])
    d = 2 * np.cbrt(3 * mass / (4 * np.pi * 2700.0))
    n = np.array([1000, 10, 1])
    Catalog(mass=mass, diameter=d, position=np.zeros((3, 3)), velocity=np.zeros((3, 3)), n_particles=n,
            n_target_particles=n, n_impactor_particles=np.zeros(3, int), mass_target=mass,
            mass_impactor=0 * mass, escaped=np.zeros(3, bool), t_escape=np.full(3, np.nan),
            total_mass=mass.sum(), target_mass=mass.sum(), impactor_mass=0.0, vapour_mass=0.0,
            settings=CatalogSettings()).write(path)


@pytest.fixture(scope="module")
def d(tmp_path_factory):
    """A folder of good, foreign and broken inputs, and of outputs that must survive."""
    d = tmp_path_factory.mktemp("bad_input")
    _catalog_file(d / "catalog.h5")
    data = (d / "catalog.h5").read_bytes()
    (d / "truncated.h5").write_bytes(data[: len(data) // 3])
    (d / "broken.checkpoint.h5").write_bytes(data[: len(data) // 3])
    (d / "notes.txt").write_text("not an HDF5 file\n")
    files = {
        "unknown_key.toml": "[scene]\nD_pb = 1e4\nd_proj = 1e3\ncolour = 'red'\n",
        "unknown_table.toml": "[scenery]\nD_pb = 1e4\n",
        "invalid.toml": "[scene\nD_pb = \n",
        "negative_size.toml": "[scene]\nD_pb = -1e4\nd_proj = 1e3\n",
        "nan_angle.toml": "[scene]\nd_proj = 1e3\nphi = nan\n",
        "material_unknown.toml": "[material]\nname = 'granite'\n",
        "material_negative.toml": BASALT.replace("density = 2700.0", "density = -2700.0"),
        "no_scene.toml": "[handoff]\ncontact_rule = 'mutual'\n[reaccumulation]\ncontact_rule = 'mutual'\n",
        "grid_unknown.toml": GRID + "colour = 'red'\n",
        "grid_negative.toml": GRID.replace("0.3", "-0.3"),
        "grid_nan.toml": GRID.replace("0.3", "nan"),
        "grid_angle.toml": GRID.replace("[45]", "[95]"),
        "evolve.toml": EVOLVE,
        "evolve_unknown.toml": EVOLVE.replace("[grid]", "[grid]\nbins = 40"),
        "evolve_negative.toml": EVOLVE.replace('d_max = "30 km"', 'd_max = "-30 km"'),
        "evolve_relation.toml": EVOLVE.replace('"morbidelli2009"', '"nope2020"'),
        "family.sfd": "30 1\n20 2\n15 3\n12 4\n10 5\n",
        "family_negative.sfd": "30 1\n20 2\n-15 3\n12 4\n",
        "family_nan.sfd": "30 1\nnan 2\n15 3\n12 4\n",
    }
    for name, text in files.items():
        (d / name).write_text(text)
    run = d / "run"        # an existing impact run: its files must stay as they are
    run.mkdir()
    (run / "config.toml").write_text("# a previous run\n")
    (run / "catalog.h5").write_bytes(data)
    out = d / "out"
    out.mkdir()
    for name in ("effective.toml", "table.csv", "result.json"):
        (out / name).write_text(f"{name} written before\n")
    return d


#: (argv with {d} for the folder, substrings the error line must hold)
CASES = [
    # relations
    ("relations --d-pb 0 --plot ''", ["--d-pb", "> 0 km", "got 0"]),
    ("relations --d-pb -3 --plot ''", ["--d-pb", "> 0 km", "got -3"]),
    ("relations --d-pb nan --plot ''", ["--d-pb", "finite", "got nan"]),
    ("relations --d-pb abc --plot ''", ["--d-pb", "invalid float value: 'abc'", "--help"]),
    ("relations --relation nope --csv {d}/out/table.csv", ["unknown relation 'nope'", "available: morbidelli2009, sevecek2017"]),
    ("relations --relation derived:{d}/catalog.h5 --plot ''", ["{d}/catalog.h5", "not a text file", "sweep summary.csv"]),
    ("relations --relation derived:{d}/missing.csv --plot ''", ["{d}/missing.csv", "no such file", "sweep summary.csv"]),
    # sph: options (the effective configuration must not be written)
    ("sph --d-pb 0 --write-config {d}/out/effective.toml", ["scene.D_pb", "finite and > 0 m", "got 0"]),
    ("sph --d-pb nan --write-config {d}/out/effective.toml", ["scene.D_pb", "finite and > 0 m", "got nan"]),
    ("sph --d-proj -1 --write-config {d}/out/effective.toml", ["scene.d_proj", "> 0 m", "got -1000"]),
    ("sph --d-proj 20 --write-config {d}/out/effective.toml", ["scene.d_proj", "(0, D_pb = 10000] m", "got 20000"]),
    ("sph --q-ratio nan --write-config {d}/out/effective.toml", ["scene.q_ratio", "finite and > 0", "got nan"]),
    ("sph --v-imp 0 --write-config {d}/out/effective.toml", ["scene.v_imp", "> 0 m/s"]),
    ("sph --phi 90 --write-config {d}/out/effective.toml", ["scene.phi", "[0, 90) deg", "got 90"]),
    ("sph --phi -5 --write-config {d}/out/effective.toml", ["scene.phi", "[0, 90) deg", "got -5"]),
    ("sph --phi nan --write-config {d}/out/effective.toml", ["scene.phi", "[0, 90) deg", "got nan"]),
    ("sph --n-target 0 --write-config {d}/out/effective.toml", ["scene.n_target", "integer >= 1", "got 0"]),
    ("sph --n-impactor -3 --write-config {d}/out/effective.toml", ["scene.n_impactor", "integer >= 1", "got -3"]),
    ("sph --t-handoff -1 --write-config {d}/out/effective.toml", ["t_handoff", "> 0 s"]),
    ("sph --output-times 1,x --write-config {d}/out/effective.toml", ["--output-times", "comma-separated numbers"]),
    # sph: configuration files
    ("sph --config {d}/unknown_key.toml --write-config {d}/out/effective.toml", ["{d}/unknown_key.toml", "unknown key(s) colour in [scene]", "allowed: D_pb"]),
    ("sph --config {d}/unknown_table.toml --write-config {d}/out/effective.toml", ["{d}/unknown_table.toml", "scenery", "allowed: material"]),
    ("sph --config {d}/invalid.toml --write-config {d}/out/effective.toml", ["{d}/invalid.toml", "not valid TOML", "line 1"]),
    ("sph --config {d}/negative_size.toml --write-config {d}/out/effective.toml", ["{d}/negative_size.toml", "scene.D_pb", "> 0 m"]),
    ("sph --config {d}/nan_angle.toml --write-config {d}/out/effective.toml", ["{d}/nan_angle.toml", "scene.phi", "[0, 90) deg"]),
    ("sph --config {d}/material_unknown.toml --write-config {d}/out/effective.toml", ["{d}/material_unknown.toml", "[material] is missing key(s): density"]),
    ("sph --config {d}/material_negative.toml --write-config {d}/out/effective.toml", ["{d}/material_negative.toml", "density", "> 0"]),
    ("sph --config {d}/catalog.h5 --write-config {d}/out/effective.toml", ["{d}/catalog.h5", "not a text file", "TOML configuration"]),
    ("sph --config {d}/missing.toml --write-config {d}/out/effective.toml", ["{d}/missing.toml", "no such file", "TOML configuration"]),
    # sph: outputs that are not snapshots are not written over
    ("sph --quiet --n-target 100 --t-handoff 1e-6 -o {d}/catalog.h5", ["{d}/catalog.h5", "fragment catalog", "not an SPH snapshot"]),
    ("sph --quiet --n-target 100 --t-handoff 1e-6 --resume -o {d}/broken.h5", ["{d}/broken.checkpoint.h5", "not a readable HDF5 file", "not an SPH snapshot"]),
    # impact (the existing run directory must stay untouched)
    ("impact --d-pb 0 -o {d}/run", ["scene.D_pb", "> 0 m", "got 0"]),
    ("impact --d-proj -0.5 -o {d}/run", ["scene.d_proj", "> 0 m", "got -500"]),
    ("impact --v-imp nan -o {d}/run", ["scene.v_imp", "finite", "got nan"]),
    ("impact --phi 95 -o {d}/run", ["scene.phi", "[0, 90) deg", "got 95"]),
    ("impact --phi -1 -o {d}/run", ["scene.phi", "[0, 90) deg", "got -1"]),
    ("impact -n 0 -o {d}/run", ["scene.n_target", "integer >= 1"]),
    ("impact --dt -5 -o {d}/run", ["dt", "> 0 s", "got -5"]),
    ("impact --n-steps 0 -o {d}/run", ["n_steps", "integer >= 1", "got 0"]),
    ("impact --contact-rule nope -o {d}/run", ["--contact-rule", "invalid choice: 'nope'", "mutual"]),
    ("impact --from-state {d}/catalog.h5 -o {d}/run", ["{d}/catalog.h5", "breakups-sph-snapshot", "fragment catalog"]),
    ("impact --from-state {d}/truncated.h5 -o {d}/run", ["{d}/truncated.h5", "not a readable HDF5 file (truncated file", "SPH snapshot"]),
    ("impact --from-state {d}/notes.txt -o {d}/run", ["{d}/notes.txt", "not a readable HDF5 file (file signature not found)", "SPH snapshot"]),
    ("impact --from-state {d}/missing.h5 -o {d}/run", ["{d}/missing.h5", "no such file", "SPH snapshot"]),
    ("impact --config {d}/unknown_key.toml -o {d}/run", ["{d}/unknown_key.toml", "unknown key(s) colour in [scene]", "allowed"]),
    ("impact --config {d}/catalog.h5 -o {d}/run", ["{d}/catalog.h5", "not a text file", "TOML configuration"]),
    ("impact --config {d}/no_scene.toml -o {d}/run", ["no fragmentation stage", "--from-state"]),
    ("impact --resume -o {d}/catalog.h5", ["output directory {d}/catalog.h5", "not a directory"]),
    # sweep
    ("sweep {d}/grid_unknown.toml -o {d}/sweep", ["{d}/grid_unknown.toml", "unknown key(s) colour in [grid]", "allowed: d_pb"]),
    ("sweep {d}/grid_negative.toml -o {d}/sweep", ["{d}/grid_negative.toml", "d_proj", "> 0 m"]),
    ("sweep {d}/grid_nan.toml -o {d}/sweep", ["{d}/grid_nan.toml", "d_proj", "finite"]),
    ("sweep {d}/grid_angle.toml -o {d}/sweep", ["{d}/grid_angle.toml", "phi", "[0, 90) deg"]),
    ("sweep {d}/invalid.toml -o {d}/sweep", ["{d}/invalid.toml", "not valid TOML"]),
    ("sweep {d}/catalog.h5 -o {d}/sweep", ["{d}/catalog.h5", "not a text file", "TOML grid file"]),
    ("sweep --paper-grid -o {d}/sweep --workers 0", ["workers", "integer >= 1", "got 0"]),
    ("sweep --paper-grid -o {d}/catalog.h5", ["output directory {d}/catalog.h5", "not a directory"]),
    # evolve
    ("evolve {d}/evolve_unknown.toml --no-progress", ["{d}/evolve_unknown.toml", "unknown key(s) bins in [grid]", "allowed"]),
    ("evolve {d}/evolve_negative.toml --no-progress", ["{d}/evolve_negative.toml", "grid.d_max", "> 0"]),
    ("evolve {d}/evolve_relation.toml --no-progress", ["{d}/evolve_relation.toml", "unknown relation 'nope2020'", "available"]),
    ("evolve {d}/invalid.toml --no-progress", ["{d}/invalid.toml", "not valid TOML"]),
    ("evolve {d}/catalog.h5 --no-progress", ["{d}/catalog.h5", "not a text file", "TOML configuration"]),
    ("evolve {d}/evolve.toml --no-progress --n-seeds 0", ["--n-seeds", ">= 1"]),
    ("evolve {d}/evolve.toml --no-progress --output {d}/catalog.h5", ["{d}/catalog.h5", "fragment catalog", "collisional run file"]),
    ("evolve {d}/evolve.toml --no-progress --no-resume --output {d}/catalog.h5", ["{d}/catalog.h5", "fragment catalog", "collisional run file"]),
    ("evolve {d}/evolve.toml --no-progress --output {d}/truncated.h5", ["{d}/truncated.h5", "not a readable HDF5 file", "collisional run file"]),
    # invert
    ("invert {d}/family.sfd --library sevecek2017 --completeness 0 --json {d}/out/result.json", ["--completeness", "> 0 km", "got 0"]),
    ("invert {d}/family.sfd --library sevecek2017 --completeness -1", ["--completeness", "> 0 km", "got -1"]),
    ("invert {d}/family.sfd --library sevecek2017 --completeness nan", ["--completeness", "> 0 km", "got nan"]),
    ("invert {d}/family.sfd --library nope --completeness 10 --plot ''", ["library 'nope'", "relations: morbidelli2009, sevecek2017"]),
    ("invert {d}/family.sfd --library sevecek2017 --completeness 10 --albedo -0.2 --plot ''", ["albedo", "[0.001, 1]", "got -0.2"]),
    ("invert {d}/family.sfd --library sevecek2017 --completeness 10 --albedo nan --plot ''", ["albedo", "[0.001, 1]", "got nan"]),
    ("invert {d}/family.sfd --library sevecek2017 --completeness 10 --confidence 1.5 --plot ''", ["confidence", "[0.01, 0.999]", "got 1.5"]),
    ("invert {d}/family.sfd --library sevecek2017 --completeness 10 --d-pb-range 50 10 --plot ''", ["d_pb_range", "min < max"]),
    ("invert {d}/family_negative.sfd --library sevecek2017 --completeness 10 --plot ''", ["{d}/family_negative.sfd:3", "finite and >= 0", "D = -15"]),
    ("invert {d}/family_nan.sfd --library sevecek2017 --completeness 10 --plot ''", ["{d}/family_nan.sfd:2", "finite and >= 0", "D = nan"]),
    ("invert {d}/catalog.h5 --library sevecek2017 --completeness 10 --plot ''", ["{d}/catalog.h5", "not a text file", "text table"]),
    ("invert {d}/missing.sfd --library sevecek2017 --completeness 10 --plot ''", ["{d}/missing.sfd", "does not exist"]),
]


def _tree(d: Path) -> dict:
    return {str(p.relative_to(d)): (hashlib.sha1(p.read_bytes()).hexdigest(), p.stat().st_mtime_ns)
            for p in sorted(d.rglob("*")) if p.is_file()}


def _argv(line: str, d: Path) -> list[str]:
    import shlex

    return shlex.split(line.replace("{d}", str(d)))


@pytest.mark.parametrize("line, expected", CASES, ids=[c[0].replace("{d}/", "")[:70] for c in CASES])
def test_bad_input_gives_one_line_and_loses_nothing(d, line, expected, capsys):
    before = _tree(d)
    try:
        code = main(_argv(line, d))
    except SystemExit as exc:  # argparse's usage errors
        code = exc.code
    err = capsys.readouterr().err
    lines = [x for x in err.strip().splitlines() if not x.startswith("sph: D_pb")]  # the run's banner
    command = line.split()[0]
    assert code == 2, (code, err)
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith(f"breakups {command}: error: "), lines[0]
    for text in expected:
        assert text.replace("{d}", str(d)) in lines[0], (text, lines[0])
    assert _tree(d) == before, "a bad input changed, removed or added a file"


@pytest.mark.parametrize("line, where", [
    ("impact --from-state {d}/truncated.h5 -o {d}/run", "{d}/truncated.h5: not a readable HDF5 file"),
    ("sph --phi 90 --config {d}/catalog.h5", "{d}/catalog.h5: not a text file"),
])
def test_bad_input_as_a_subprocess(d, line, where):
    import breakups

    before = _tree(d)
    env = dict(os.environ, PYTHONPATH=str(Path(breakups.__file__).parents[1]))
    res = subprocess.run([sys.executable, "-m", "breakups.cli", *_argv(line, d)], capture_output=True, text=True,
                         env=env, timeout=120)
    assert res.returncode == 2
    assert res.stderr.count("\n") == 1 and "Traceback" not in res.stderr, res.stderr
    assert where.replace("{d}", str(d)) in res.stderr
    assert _tree(d) == before
