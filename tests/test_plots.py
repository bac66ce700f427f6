"""The project's figures: every plotting function renders a PNG whose log axes carry readable,
non-overlapping labels (plain numbers where the range allows), whose axes are labelled, and
whose legend says what is left out; the catalog's SFD draws only sound fits, over their window."""
from __future__ import annotations

import itertools
import math

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from sph.catalog.fragments import Catalog, CatalogSettings  # noqa: E402

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture
def figures(monkeypatch):
    """The figures passed to breakups.atomic.save_figure, kept open for inspection."""
    import matplotlib.pyplot as plt

    import breakups.atomic

    kept, save = [], breakups.atomic.save_figure

    def keep(fig, path, dpi=None, *, close=True):
        kept.append(fig)
        return save(fig, path, dpi, close=False)

    monkeypatch.setattr(breakups.atomic, "save_figure", keep)
    yield kept
    for fig in kept:
        plt.close(fig)


def tick_labels(axis):
    """The visible, non-empty tick labels (major and minor) inside the view of ``axis``."""
    lo, hi = sorted(axis.get_view_interval())
    k = 0 if axis.axis_name == "x" else 1
    return [t for t in axis.get_ticklabels(which="both")
            if t.get_visible() and t.get_text() and lo <= t.get_position()[k] <= hi]


def assert_readable(fig, path):
    """A PNG was written; titles and axis labels lie inside the figure; on every log axis with
    labels: at least two, none overlapping, plain numbers when the view lies within 1e-4..1e6.
    Returns {axes: (xlabel, ylabel)}."""
    assert path.read_bytes()[:8] == PNG
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    for ax in fig.axes:
        for text in (ax.title, ax.xaxis.label, ax.yaxis.label):
            box = text.get_window_extent(renderer)
            assert not text.get_text() or (box.x0 >= -1 and box.y0 >= -1 and box.x1 <= fig.bbox.x1 + 1
                                           and box.y1 <= fig.bbox.y1 + 1), f"{text.get_text()!r} runs off the figure"
        for axis in (ax.xaxis, ax.yaxis):
            labels = tick_labels(axis)
            if axis.get_scale() != "log" or not labels:
                continue
            texts = [t.get_text() for t in labels]
            boxes = [t.get_window_extent(renderer) for t in labels]
            overlapping = [(texts[i], texts[j]) for i, j in itertools.combinations(range(len(boxes)), 2)
                           if boxes[i].overlaps(boxes[j])]
            assert not overlapping, f"{ax.get_title()!r} {axis.axis_name}: overlapping tick labels {overlapping}"
            assert len(texts) >= 2, f"{ax.get_title()!r} {axis.axis_name}: one tick label only, {texts}"
            lo, hi = sorted(axis.get_view_interval())
            if 1e-4 <= lo and hi < 1e6:
                for text in texts:
                    float(text.replace("\N{MINUS SIGN}", "-"))  # a plain number, not 10^k
    return {ax: (ax.get_xlabel(), ax.get_ylabel()) for ax in fig.axes}


def legend_texts(ax):
    leg = ax.get_legend()
    return [t.get_text().replace("\n", " ") for t in leg.get_texts()] if leg else []


# ---------------------------------------------------------------------------------------------
# the fragment catalog


def catalog(diameters, velocity=None, lr=None):
    """A catalog of basalt spheres of ``diameters`` [m] (one particle = the smallest), with a
    largest remnant of diameter ``lr`` first if given, at rest unless ``velocity``."""
    d = np.sort(np.asarray(diameters, float))[::-1]
    if lr is not None:
        d = np.concatenate([[lr], d])
    mass = 2700.0 * np.pi / 6 * d ** 3
    n = mass.size
    n_particles = np.maximum(np.rint(mass / mass.min()), 1).astype(np.int64)
    v = np.zeros((n, 3)) if velocity is None else np.asarray(velocity, float)
    return Catalog(mass=mass, diameter=d, position=np.zeros((n, 3)), velocity=v, n_particles=n_particles,
                   n_target_particles=n_particles, n_impactor_particles=np.zeros(n, int), mass_target=mass,
                   mass_impactor=0 * mass, escaped=np.zeros(n, bool), t_escape=np.full(n, np.nan),
                   total_mass=mass.sum(), target_mass=mass.sum(), impactor_mass=0.0, vapour_mass=0.0,
                   settings=CatalogSettings())


@pytest.fixture
def breakup():
    """A largest remnant of 8 km over N(>D) ~ D^-2.5 from 0.2 km to ~3 km: D spans 0.2-8 km, a
    view with a single decade tick (1 km), where matplotlib labels 2, 3, 4, 6 x 10^-1 on top of
    each other."""
    rng = np.random.default_rng(3)
    return catalog((1.0 - rng.random(600)) ** (-1 / 2.5) * 200.0, lr=8e3)


def test_fit_problem_defines_a_sound_fit():
    from fits.sfd import PowerLawFit, TwoSlopeFit
    from sph.catalog.plots import fit_problem

    good = PowerLawFit(q=-2.5, c=1.0, q_err=0.2, c_err=0.05, d_min=900.0, d_max=3300.0, n_points=19, rms=0.1)
    assert fit_problem(good) is None
    assert fit_problem("the window holds 2 points") == "the window holds 2 points"
    assert fit_problem(PowerLawFit(**{**vars(good), "q": -0.5})) == "q = -0.5 outside [-8, -1]"
    assert fit_problem(PowerLawFit(**{**vars(good), "q_err": 1.5})).endswith("error above 1")
    assert fit_problem(PowerLawFit(**{**vars(good), "c_err": math.inf})) == "c_err not finite"
    assert fit_problem(PowerLawFit(**{**vars(good), "n_points": 5})) == "5 SFD points in the window, 6 needed"
    two = TwoSlopeFit(q1=-1.34, q2=-12.27, D0=1008.0, c=0.68, q1_err=0.18, q2_err=6.9, D0_err=124.0, c_err=0.12,
                      k=10.0, n_points=19, rms=0.04)  # the fit to OpenSPH's reference state
    assert fit_problem(two, (933.0, 3309.0)) == "q2 = -12.3 outside [-8, -1]"
    bent = TwoSlopeFit(**{**vars(two), "q2": -3.0, "q2_err": 0.3})
    assert fit_problem(bent, (933.0, 3309.0)) is None
    assert fit_problem(TwoSlopeFit(**{**vars(bent), "n_points": 11}), (933.0, 3309.0)).startswith("11 SFD points")
    assert fit_problem(bent, (1100.0, 3309.0)) == "bend D0 = 1.01 km outside the window 1.1-3.31 km"


def test_sfd_plot_has_readable_axes_and_leaves_an_unsound_fit_out(breakup, figures, tmp_path):
    from fits.sfd import TwoSlopeFit

    cat = breakup
    lo, hi = cat.fit_window()
    fits = cat.fits()
    assert not isinstance(fits["power_law"], str)
    unsound = TwoSlopeFit(q1=-1.34, q2=-12.27, D0=math.sqrt(lo * hi), c=0.68, q1_err=0.18, q2_err=6.9,
                          D0_err=124.0, c_err=0.12, k=10.0, n_points=19, rms=0.04)
    cat.fits = lambda: {**fits, "two_slope": unsound}  # noqa: E731 - this instance only
    path = cat.plot_sfd(tmp_path / "sfd.png")
    (ax,) = figures[-1].axes
    assert assert_readable(figures[-1], path)[ax] == ("D [km]", "N(>D)")
    drawn = [line.get_label() for line in ax.get_lines() if len(line.get_xdata())]
    assert not any(label.startswith("Eqs. (16-17)") for label in drawn), drawn
    assert "Eqs. (16-17) fit left out: q2 = -12.3 outside [-8, -1]" in legend_texts(ax)
    # the sound power law is drawn, over its window only
    (line,) = [line for line in ax.get_lines() if line.get_label().startswith("Eq. (15):")]
    x, fit = line.get_xdata(), fits["power_law"]
    assert x.min() >= fit.d_min / 1e3 * (1 - 1e-9) and x.max() <= fit.d_max / 1e3 * (1 + 1e-9)


def test_sfd_plot_draws_a_sound_two_slope_fit_within_the_window(breakup, figures, tmp_path):
    from fits.sfd import TwoSlopeFit

    cat = breakup
    lo, hi = cat.fit_window()
    sound = TwoSlopeFit(q1=-3.0, q2=-2.0, D0=math.sqrt(lo * hi), c=1.0, q1_err=0.3, q2_err=0.3, D0_err=100.0,
                        c_err=0.1, k=10.0, n_points=19, rms=0.05)
    cat.fits = lambda: {"power_law": "fewer than 3 fragments", "two_slope": sound}  # noqa: E731
    cat.plot_sfd(tmp_path / "sfd.png")
    (ax,) = figures[-1].axes
    (line,) = [line for line in ax.get_lines() if line.get_label().startswith("Eqs. (16-17):")]
    x = line.get_xdata()
    assert x.min() >= lo / 1e3 * (1 - 1e-9) and x.max() <= hi / 1e3 * (1 + 1e-9)
    assert "Eq. (15) fit left out: fewer than 3 fragments" in legend_texts(ax)


def test_speed_and_angle_plots_label_their_axes_and_what_they_leave_out(figures, tmp_path):
    rng = np.random.default_rng(1)
    n = 200
    v = rng.normal(size=(n, 3)) * 10 ** rng.uniform(0, 2.5, n)[:, None]
    v[:3] = [[2e3, 0, 0], [0, -3e3, 0], [0, 0, 5e3]]  # three outliers above v_cut
    cat = catalog(rng.uniform(200.0, 1000.0, n), velocity=np.vstack([np.zeros((1, 3)), v]), lr=8e3)
    assert cat.largest_remnant_exists
    path = cat.plot_speeds(tmp_path / "speeds.png")
    (ax,) = figures[-1].axes
    assert assert_readable(figures[-1], path)[ax] == ("v_ej [m/s]", "dN (fragments per bin)")
    assert "left out: the largest remnant, 3 above 1000 m/s" in legend_texts(ax)
    path = cat.plot_angles(tmp_path / "angles.png")
    (ax,) = figures[-1].axes
    xlabel, ylabel = assert_readable(figures[-1], path)[ax]
    assert xlabel.startswith("direction in the impact plane [deg]") and ylabel == "fragments per 5 deg bin"
    assert ax.get_title().endswith("left out: the largest remnant, 3 above 1000 m/s")
    assert [p.name for p in cat.plot_all(tmp_path / "c")] == ["c_sfd.png", "c_speeds.png", "c_angles.png"]


# ---------------------------------------------------------------------------------------------
# fits: the relations plot, Fig. 4 and Fig. 1 of a sweep


def test_relation_plot(figures, tmp_path):
    from fits import relations
    from fits.cli import grid_table, plot_relation

    rel = relations.get("sevecek2017")
    plot_relation(rel, tmp_path / "rel.png", grid_table(rel))
    axes = assert_readable(figures[-1], tmp_path / "rel.png")
    assert [y for _, y in axes.values()] == ["q", "c", "M_lr / M_tot", "M_lf / M_tot"]
    assert list(axes.values())[-1][0] == "Q_eff/Q*_D"
    lr_panel = figures[-1].axes[2]
    assert legend_texts(lr_panel) == ["dotted: no largest remnant (M_lr <= M_lf)"]


def sweep_summary(path, n_target=None):
    """A summary.csv of 15 runs (3 sizes x 5 speeds at 45 deg) from Eqs. (21)-(24), two of them
    without a largest remnant, one without q, and a failed run; with ``n_target`` its grid.toml."""
    from breakups.summary import write_summary
    from fits import effective_impact_energy, impact_energy, qd_star
    from fits.relations import Sevecek2017

    rel, rows = Sevecek2017(), []
    for d in (293.0, 736.0, 1848.0):
        for v in (3e3, 4e3, 5e3, 6e3, 7e3):
            x = float(effective_impact_energy(1e4, d, v, 45.0) / qd_star(1e4))
            rows.append({"name": f"d{d:g}_v{v:g}", "d_pb": 1e4, "d_proj": d, "v_imp": v, "phi": 45.0,
                         "q_ratio": float(impact_energy(1e4, d, v) / qd_star(1e4)), "q_eff_ratio": x,
                         "m_lr": float(rel.largest_remnant(x, v)), "m_lf": float(rel.largest_fragment(x, v)),
                         "q": float(rel.slope(x, v)), "n_fragments": 100, "status": "done", "wall_s": 1.0,
                         "diagnosis": ""})
    rows[-1]["m_lr"] = rows[-2]["m_lr"] = float("nan")
    rows[0]["q"] = float("nan")
    rows.append(dict(rows[1], name="broken", status="failed"))
    write_summary(path, rows, ["# test"])
    if n_target:
        path.with_name("grid.toml").write_text(f"[run]\nn_target = {n_target}\n")
    return path


def test_fig4_plot_says_which_runs_it_leaves_out(figures, tmp_path):
    from fits.derive import plot_summary

    summary = sweep_summary(tmp_path / "summary.csv", n_target=10_000)
    plot_summary(summary, tmp_path / "fig4.png")
    axes = assert_readable(figures[-1], tmp_path / "fig4.png")
    lr, lf, q = figures[-1].axes
    assert [axes[a][1] for a in (lr, lf, q)] == ["M_lr / M_pb", "M_lf / M_pb", "q"]
    assert axes[q][0] == "Q_eff / Q*_D"
    assert "2 runs without a largest remnant: not drawn" in legend_texts(lr)
    assert legend_texts(lf) == ["8 particles: not fitted below"]
    assert legend_texts(q) == ["1 runs without a fitted q: not drawn"]
    assert "15 runs (1 unfinished, not drawn)\ncurves: sevecek2017" in lr.get_title()


def test_fig1_plot_of_a_sweeps_sfds(figures, tmp_path):
    import h5py

    from breakups.summary import read_summary
    from fits.derive import plot_grid_sfds

    s = read_summary(sweep_summary(tmp_path / "summary.csv"))
    rng = np.random.default_rng(5)
    for name in s["name"][s["status"] == "done"]:
        (tmp_path / "runs" / name).mkdir(parents=True)
        d = np.concatenate([[7e3], (1.0 - rng.random(300)) ** (-1 / 2.5) * 200.0])  # 0.2-7 km
        with h5py.File(tmp_path / "runs" / name / "catalog.h5", "w") as f:
            f["fragments/diameter"] = d
    plot_grid_sfds(tmp_path, tmp_path / "fig1.png", phi=45.0)
    axes = assert_readable(figures[-1], tmp_path / "fig1.png")
    assert all(y == "N(>D)" for _, y in axes.values()) and list(axes.values())[-1][0] == "D [km]"


# ---------------------------------------------------------------------------------------------
# collisional: SFDs of a run, the inversion and its sensitivity


def test_collisional_sfd_plot(tmp_path):
    import matplotlib.pyplot as plt

    import collisional
    from collisional.plotting import plot_sfds

    cfg = {"run": {"t_end": "100 Myr", "output_every": "50 Myr", "seeds": [1, 2], "output": ""},
           "grid": {"d_min": "10 m", "d_max": "30 km", "mass_ratio": 2.0},
           "numerics": {"dt_max": "10 Myr"}, "fragments": {"relation": "morbidelli2009"},
           "population": [{"name": "belt", "density": 2500, "qstar": "benz_asphaug_1999",
                           "initial": {"power_law": {"slope": -2.3, "number_at": 1e8, "diameter_at": "10 m",
                                                     "d_max": "25 km"}}}]}
    run = collisional.evolve(cfg, progress=False)
    fig = plot_sfds(run, path=tmp_path / "sfds.png")
    try:
        (ax,) = fig.axes
        assert assert_readable(fig, tmp_path / "sfds.png")[ax] == ("D [km]", "N(>=D)")
        assert "thin: the 1 other seeds" in legend_texts(ax)
    finally:
        plt.close(fig)


def test_inversion_plot(figures, tmp_path):
    from collisional.inverse import RelationLibrary, invert, relation_family

    lib = RelationLibrary("sevecek2017", x=(0.3, 1.0, 3.0), v_imp=(3e3, 5e3, 7e3))
    fam = relation_family("sevecek2017", 25e3, 5e3, phi=45.0, x=1.0)
    res = invert(fam.sfd, lib, 1.5e3, method="poisson", n_bootstrap=0)
    path = res.plot(tmp_path / "fit.png")
    (ax,) = figures[-1].axes
    assert assert_readable(figures[-1], path)[ax] == ("D [km]", "N(>=D)")
    assert legend_texts(ax)[-1] == f"{len(res.ranked) - 3} worse-fitting runs: not drawn"


def test_sensitivity_plot(figures, tmp_path):
    from collisional.sensitivity import Row, plot_sensitivity

    rows = [Row(library="durda", albedo=a, completeness=c * math.sqrt(0.2 / a), interlopers_removed=removed,
                members=100, d_pb=30e3 + 1e3 * k, interval=(28e3, 33e3), best_run="x", spread=(29e3, 31e3))
            for k, (a, c, removed) in enumerate(itertools.product((0.15, 0.2, 0.3), (0.6e3, 1e3, 2e3, 5e3, 12e3),
                                                                  (True, False)))]
    path = plot_sensitivity(rows, 0.2, 2e3, tmp_path / "sens.png")
    left, right = figures[-1].axes
    axes = assert_readable(figures[-1], path)
    assert axes[right][0] == "completeness limit [km] (p_V = 0.2)" and axes[left][1] == "D_pb [km]"


def test_fig4_plot_joins_the_runs_of_another_resolution(figures, tmp_path):
    """With ``against``: the runs in both sweeps drawn again as stars, each joined to ours by a
    vertical line, and the legend and title name the other resolution."""
    from breakups.summary import COLUMNS, read_summary, write_summary
    from fits.derive import plot_summary

    summary = sweep_summary(tmp_path / "summary.csv", n_target=10_000)
    s = read_summary(summary)
    (tmp_path / "high").mkdir()
    rows = [{k: s[k][i].item() for k in COLUMNS} for i in (4, 9, 12)]  # d293 v7, d736 v7, d1848 v5
    for r in rows:
        r["m_lf"] *= 0.5
    write_summary(tmp_path / "high" / "summary.csv", rows)
    (tmp_path / "high" / "grid.toml").write_text("[run]\nn_target = 100000\n")
    plot_summary(summary, tmp_path / "fig4.png", against=tmp_path / "high" / "summary.csv")
    assert_readable(figures[-1], tmp_path / "fig4.png")
    lr, lf, q = figures[-1].axes
    stars = [line for line in lf.get_lines() if line.get_marker() == "*"]
    assert len(stars) == 3
    assert sorted(line.get_ydata()[0] for line in stars) == pytest.approx(sorted(r["m_lf"] for r in rows))
    joins = [line for line in lf.get_lines() if len(line.get_xdata()) == 2 and line.get_xdata()[0] == line.get_xdata()[1]]
    assert len(joins) == 3
    assert "N = 1e5, same scenes" in legend_texts(lr)
    assert "(N = 1e4): 15 runs (1 unfinished, not drawn)\nstars: 3 of them at N = 1e5\n" in lr.get_title()
