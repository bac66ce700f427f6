"""A tiny projectile resolved by few particles (issue 12, item 4): the floor on the impactor's
particle count (refused below IMPACTOR_PARTICLE_FLOOR, a warning below the paper's 100), its
one-line messages, and unequal particle masses (the impactor's particles lighter than the
target's, as in the paper)."""
import warnings

import numpy as np
import pytest

from breakups.cli import main
from sph.fragmentation.config import IMPACTOR_PARTICLE_FLOOR, PAPER_IMPACTOR_PARTICLES, FragmentationConfig, Scene
from sph.fragmentation.runner import prepare
from sph.fragmentation.initial import impact_scene
from sph.fragmentation.state import IMPACTOR, TARGET

D_SMALL = 293.0   # the paper's smallest projectile [m], on the 10 km target


@pytest.mark.parametrize("name", ["n_impactor", "impactor_min_particles"])
def test_below_the_floor_is_refused_naming_the_parameter(name):
    assert IMPACTOR_PARTICLE_FLOOR == 10 and PAPER_IMPACTOR_PARTICLES == 100
    with pytest.raises(ValueError, match=rf"^scene.{name} must be an integer >= 10 \(fewer particles do not "
                                         rf"resolve the projectile\), got 9$"):
        Scene(d_proj=D_SMALL, **{name: 9})
    Scene(d_proj=D_SMALL, **{name: 10})


def test_a_lattice_that_rounds_below_the_floor_is_refused():
    """hcp_sphere(4) is one particle: asked directly, the scene builder refuses it."""
    with pytest.raises(ValueError, match=r"particles \(scene.n_impactor, scene.impactor_min_particles\) give a "
                                         r"lattice of 1 for d = 293 m; it needs >= 10"):
        impact_scene(10e3, D_SMALL, 5e3, 45.0, 2000, 4, 2700.0, 1.2)


def test_few_impactor_particles_warn_and_are_lighter_than_the_target_ones():
    few = FragmentationConfig(scene=Scene(d_proj=D_SMALL, n_target=2000, n_impactor=30))
    with pytest.warns(UserWarning, match=r"the projectile \(d = 293 m\) has only 39 particles, fewer than the "
                                         r"paper's 100 \(scene.n_impactor, scene.impactor_min_particles\)"):
        state, _, _ = prepare(few)
    m_t, m_i = state.m[state.body == TARGET][0], state.m[state.body == IMPACTOR][0]
    m_proj = 2700.0 * np.pi / 6 * D_SMALL ** 3
    assert np.count_nonzero(state.body == IMPACTOR) == 39
    assert state.m[state.body == IMPACTOR].sum() == pytest.approx(m_proj, rel=1e-12)
    assert m_i / m_t == pytest.approx(1.28e-3, rel=0.01)   # unequal masses: 1/780 of a target particle
    # the paper's resolution: max(100, N_target (d/D_pb)^3) = 100 requested (105 built), no warning
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        state, _, _ = prepare(FragmentationConfig(scene=Scene(d_proj=D_SMALL, n_target=2000)))
    assert np.count_nonzero(state.body == IMPACTOR) >= PAPER_IMPACTOR_PARTICLES


def test_cli_warns_in_one_line_and_refuses_in_one_line(tmp_path, capsys):
    out = tmp_path / "tiny.h5"
    argv = ["sph", "--d-proj", "0.293", "--n-target", "500", "--t-handoff", "1e-4", "--quiet", "-o", str(out)]
    assert main(argv + ["--n-impactor", "30"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("breakups sph: warning: scene: the projectile (d = 293 m) has only 39")
    assert out.exists()
    out.unlink()
    assert main(argv + ["--n-impactor", "5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["breakups sph: error: scene.n_impactor must be an integer >= 10 (fewer particles do not resolve "
                   "the projectile), got 5"]
    assert not out.exists()
