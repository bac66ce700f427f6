"""fits.derive: refitting the Sevecek et al. (2017) forms recovers injected coefficients."""
from dataclasses import replace

import numpy as np
import pytest

from fits.derive import refit_sevecek2017
from fits.relations import Sevecek2017, Sevecek2017Coefficients


def test_refit_recovers_injected_coefficients():
    truth = Sevecek2017Coefficients(q_v=1.1, q_x=0.09, lr_a=0.9, lr_b=1.2, lf_a=0.4, lf_b=0.25, lf_c=15.0)
    rel = Sevecek2017(truth)
    rng = np.random.default_rng(0)
    x = 10 ** rng.uniform(-2, 1.3, 300)
    v = rng.choice([3e3, 4e3, 5e3, 6e3, 7e3], 300)
    noise = lambda: 10 ** rng.normal(0, 0.02, x.size)  # noqa: E731 - 5 % scatter
    lr = rel.largest_remnant(x, v) * noise()
    lr[~rel.has_largest_remnant(x, v)] = np.nan     # runs without a largest remnant
    lf = rel.largest_fragment(x, v) * noise()
    q = rel.slope(x, v) + rng.normal(0, 0.02, x.size)
    res = refit_sevecek2017(x, v, lr, lf, q)
    got = res.relation.coefficients
    for name in ("q_v", "q_x", "lr_a", "lr_b", "lf_a", "lf_b", "lf_c"):
        assert getattr(got, name) == pytest.approx(getattr(truth, name), rel=0.08), name
        assert res.errors[name] > 0
    assert res.n_points["largest_fragment"] == 300
    # the paper's coefficients are measurably worse on these data than the refit ones
    paper = Sevecek2017()
    err = lambda r: np.nanmean((np.log10(r.largest_fragment(x, v)) - np.log10(lf)) ** 2)  # noqa: E731
    assert err(res.relation) < 0.5 * err(paper)


def test_refit_from_several_starts_leaves_the_plateau_of_eq23():
    """Eq. (23) is flat in lr_b once 56 exp(-lr_b v) has vanished: a fit started there stays there
    (lr_b = 1000), and one started also from the paper's coefficients keeps the better minimum."""
    truth = Sevecek2017Coefficients(lr_a=0.29, lr_b=1.43)
    rel, rng = Sevecek2017(truth), np.random.default_rng(1)
    x = 10 ** rng.uniform(-2, 1.3, 120)
    v = rng.choice([3e3, 4e3, 5e3, 6e3, 7e3], x.size)
    lr = np.where(rel.has_largest_remnant(x, v), rel.largest_remnant(x, v), np.nan) * 10 ** rng.normal(0, 0.01, x.size)
    plateau = Sevecek2017Coefficients(lr_a=0.38, lr_b=1e3)
    stuck = refit_sevecek2017(x, v, largest_remnant=lr, start=plateau).relation.coefficients
    assert stuck.lr_b == pytest.approx(1e3)
    got = refit_sevecek2017(x, v, largest_remnant=lr, start=[plateau, Sevecek2017Coefficients()]).relation.coefficients
    assert got.lr_a == pytest.approx(0.29, rel=0.03) and got.lr_b == pytest.approx(1.43, rel=0.03)


def test_refit_partial_and_errors():
    x, v = np.logspace(-2, 1, 10), np.full(10, 5e3)
    res = refit_sevecek2017(x, v, slope=Sevecek2017().slope(x, v))
    assert res.relation.coefficients.lr_a == Sevecek2017Coefficients().lr_a  # untouched
    with pytest.raises(ValueError, match="at least"):
        refit_sevecek2017(x[:2], v[:2], slope=[-3.0, -2.5])
    with pytest.raises(ValueError, match="shape"):
        refit_sevecek2017(x, v, slope=[-3.0])
    with pytest.raises(ValueError, match="x must be finite"):
        refit_sevecek2017(-x, v)
    import astropy.units as u

    in_kms = refit_sevecek2017(x, v / 1e3 * u.km / u.s, slope=Sevecek2017().slope(x, v))
    assert in_kms.relation.coefficients == res.relation.coefficients


def synthetic_summary(path, truth, scatter, seed=0):
    """A sweep summary of the paper's 125 scenes from Eqs. (21)-(24) with ``truth``, each run
    off by ``scatter`` (dex for the masses, absolute for q): the scatter over impact angles."""
    from breakups.summary import write_summary
    from fits import effective_impact_energy, impact_energy, qd_star
    from fits.cli import PAPER_D_PROJ, PAPER_PHI, PAPER_V_IMP

    rel, rng, rows = Sevecek2017(truth), np.random.default_rng(seed), []
    for d in PAPER_D_PROJ:
        for v in PAPER_V_IMP:
            for phi in PAPER_PHI:
                x = float(effective_impact_energy(1e4, d, v, phi) / qd_star(1e4))
                to_pb = 1 + (d / 1e4) ** 3  # the relations give fractions of M_tot, the summary of M_pb
                lr = rel.largest_remnant(x, v) if rel.has_largest_remnant(x, v) else np.nan
                rows.append({"name": f"d{d}_v{v}_phi{phi}", "d_pb": 1e4, "d_proj": d, "v_imp": v, "phi": phi,
                             "q_ratio": float(impact_energy(1e4, d, v) / qd_star(1e4)), "q_eff_ratio": x,
                             "m_lr": lr * to_pb * 10 ** rng.normal(0, scatter),
                             "m_lf": rel.largest_fragment(x, v) * to_pb * 10 ** rng.normal(0, scatter),
                             "q": rel.slope(x, v) + rng.normal(0, scatter), "n_fragments": 100,
                             "status": "done", "wall_s": 60.0, "diagnosis": ""})
    rows.append(dict(rows[0], name="broken", m_lr=5.0, m_lf=5.0, q=9.0, status="failed", diagnosis="x"))
    write_summary(path, rows, ["# synthetic"])
    return path


def test_derive_from_a_sweep_summary_recovers_the_relation(tmp_path, capsys):
    from fits import relations
    from fits.derive import derive_from_summary

    truth = Sevecek2017Coefficients(q_v=1.1, q_x=0.09, lr_a=0.9, lr_b=1.2, lf_a=0.4, lf_b=0.25, lf_c=15.0)
    names = ("q_v", "q_x", "lr_a", "lr_b", "lf_a", "lf_b", "lf_c")
    path = synthetic_summary(tmp_path / "summary.csv", truth, 0.02)
    res = derive_from_summary(path)
    got = res.relation.coefficients
    for name in names:
        assert getattr(got, name) == pytest.approx(getattr(truth, name), rel=0.1), name
        assert abs(getattr(got, name) - getattr(truth, name)) < 5 * res.errors[name], name
    assert res.n_points["largest_fragment"] == 125  # the failed row is left out
    # the errors come from the scatter over angles: twice the scatter, about twice the errors
    wide = derive_from_summary(synthetic_summary(tmp_path / "wide.csv", truth, 0.04))
    for name in names:
        assert 1.4 < wide.errors[name] / res.errors[name] < 2.8, name
    # by name, where relations are named
    rel = relations.get(f"derived:{path}", v_policy="extrapolate")
    assert rel.coefficients == got and rel.v_policy == "extrapolate" and rel.name == f"derived:{path}"
    from breakups.cli import main

    again = synthetic_summary(tmp_path / "again.csv", replace(truth, lr_a=0.5), 0.02)
    path.write_text(again.read_text())  # the sweep went on: the same name is fitted again
    assert relations.get(f"derived:{path}").coefficients.lr_a == pytest.approx(0.5, rel=0.1)
    assert main(["relations", "--relation", f"derived:{path}", "--plot", ""]) == 0
    assert f"# relation derived:{path}" in capsys.readouterr().out
    with pytest.raises(ValueError, match="finished run"):
        (tmp_path / "few.csv").write_text("\n".join(path.read_text().splitlines()[:4]) + "\n")
        derive_from_summary(tmp_path / "few.csv")
    with pytest.raises(ValueError, match="not a sweep summary"):
        (tmp_path / "other.csv").write_text("a,b\n1,2\n")
        relations.get(f"derived:{tmp_path / 'other.csv'}")


def test_fig4_plot_of_a_summary_and_its_distance_to_digitised_points(tmp_path):
    from breakups.summary import read_summary
    from fits.derive import fig4_distance, plot_summary

    path = synthetic_summary(tmp_path / "summary.csv", Sevecek2017Coefficients(), 0.0)
    s = read_summary(path)
    done = s["status"] == "done"
    # "digitised" points: ours, the masses 0.1 dex higher, q 0.2 higher (first row: calibration)
    folder = tmp_path / "fig4"
    folder.mkdir()
    for dat, col, shift in (("Mlr", "m_lr", 10 ** 0.1), ("Mlf", "m_lf", 10 ** 0.1), ("q", "q", 0.2)):
        ok = done & np.isfinite(s[col])
        y = s[col][ok] * shift if dat != "q" else s[col][ok] + shift
        np.savetxt(folder / f"sevecek2017_Fig4_{dat}.dat", np.vstack([[1, 1], np.column_stack([s["q_eff_ratio"][ok], y])]))
    dist = plot_summary(path, tmp_path / "fig4.png", digitised=folder)
    assert (tmp_path / "fig4.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert dist["m_lf"] <= 0.1 + 1e-9 and dist["q"] <= 0.2 + 1e-9  # the shifted copy is at most that far
    assert dist["m_lf"] > 0.01 and dist["q"] > 0.02  # and not mistaken for the calibration row or ourselves
    assert plot_summary(path, tmp_path / "plain.png") == {}
    assert fig4_distance([1.0, 10.0], [0.5, 0.1], [1.0, 10.0], [0.5, 0.1]) == 0.0
    assert fig4_distance([1.0], [-3.0], [10.0, 100.0], [-3.0, -3.0], log_y=False) == pytest.approx(1.0)


def test_durda_match_takes_the_nearest_angle_then_the_nearest_q_ratio():
    """Fig. 1's comparison: the Durda et al. (2007) run at the nearest impact angle whose
    Q/Q*_D (Eq. 14, Benz & Asphaug 1999 at its 100 km target) is nearest in log10, then in speed."""
    from types import SimpleNamespace

    from fits.derive import durda_match
    from fits.energy import impact_energy, qd_star

    D = 100e3
    q_star = qd_star(D)

    def run(name, ratio, v, phi):  # a projectile giving Q/Q*_D = ratio at v
        d = D * (2.0 * ratio * q_star / v ** 2) ** (1.0 / 3.0)
        return SimpleNamespace(name=name, d_target=D, d_proj=d, v_imp=v, phi=phi, sfd=None)

    library = [run("a", 0.5, 5e3, 45.0), run("b", 2.0, 5e3, 45.0), run("c", 1.6, 3e3, 45.0),
               run("d", 1.6, 5e3, 30.0)]
    best, q = durda_match(1.63, 5e3, 45.0, library)
    assert best.name == "c" and q == pytest.approx(1.6, rel=1e-9)  # Q/Q*_D before speed
    assert durda_match(1.63, 5e3, 31.0, library)[0].name == "d"          # angle first
    same_q = [run("slow", 1.6, 5e3, 45.0), run("fast", 1.6, 7e3, 45.0)]
    assert durda_match(1.6, 6.5e3, 45.0, same_q)[0].name == "fast"      # equal Q/Q*_D: speed decides
    assert durda_match(0.6, 3e3, 45.0, library)[0].name == "a"
    assert impact_energy(D, best.d_proj, best.v_imp) / q_star == pytest.approx(q)


# ---------------------------------------------------------------------------------------------
# fits.derive.compare_forms: the paper's forms next to alternatives with free coefficients

def test_compare_forms_on_the_papers_relations(tmp_path):
    """Runs drawn from Eqs. (21)-(24) with 0.05 (dex) scatter: the paper's form has the lowest
    BIC of each quantity and its RMS residual is the scatter (within 20 %)."""
    from fits.derive import compare_forms, format_comparison

    path = synthetic_summary(tmp_path / "summary.csv", Sevecek2017Coefficients(), 0.05)
    fits = compare_forms(path)
    assert [(f.quantity, f.form) for f in fits] == [
        ("m_lr", "sevecek2017_eq23"), ("m_lr", "linear_break"), ("m_lr", "leinhardt_stewart2012"),
        ("m_lr", "logistic_v"), ("m_lf", "sevecek2017_eq24"), ("m_lf", "power_law_v"),
        ("m_lf", "broken_power_law_v"), ("q", "sevecek2017_eq21"), ("q", "linear_logx_v")]
    for f in fits:
        if f.form.startswith("sevecek2017"):
            assert f.d_bic == 0.0 and f.rms == pytest.approx(0.05, rel=0.2), f
            assert f.n_points == (125 if f.quantity != "m_lr" else 122)  # 3 runs without a largest remnant
        else:
            assert f.d_bic > 2.0, f  # lowest: no alternative within 2 of the paper's form
        assert f.n_params == len(f.params)
        assert f.aic - f.bic == pytest.approx((f.n_params + 1) * (2 - np.log(f.n_points)))
    table = format_comparison(fits)
    assert len(table.splitlines()) == len(fits) + 1 and "lr_a=" in table and "dBIC" in table
    # a table of read_summary's columns works as the file does
    from breakups.summary import read_summary

    assert compare_forms(read_summary(path), quantities=("q",)) == [f for f in fits if f.quantity == "q"]


ALTERNATIVE_TRUTHS = {"logistic_v": (1.5, 0.2, 0.1), "broken_power_law_v": (-2.0, -0.1, -1.0, 0.8, 0.3),
                      "linear_logx_v": (-3.0, 0.8, -0.1)}


@pytest.mark.parametrize("name", sorted(ALTERNATIVE_TRUTHS))
def test_compare_forms_picks_the_alternative_the_runs_come_from(tmp_path, name):
    """Runs drawn from an alternative form (0.05 scatter, the paper's 125 scenes): it wins by more
    than 10 in BIC (strong evidence) over every other form, and recovers its coefficients."""
    from breakups.summary import read_summary
    from fits.derive import ALTERNATIVE_FORMS, compare_forms

    form = next(f for f in ALTERNATIVE_FORMS if f.name == name)
    s = read_summary(synthetic_summary(tmp_path / "summary.csv", Sevecek2017Coefficients(), 0.05))
    y = form.model(s["q_eff_ratio"], s["v_imp"] / 1e3, *ALTERNATIVE_TRUTHS[name])
    y = y + np.random.default_rng(1).normal(0, 0.05, y.size)
    s[form.quantity] = y if form.quantity == "q" else 10 ** y * (1 + (s["d_proj"] / s["d_pb"]) ** 3)  # of M_pb
    fits = {f.form: f for f in compare_forms(s, quantities=(form.quantity,))}
    best = fits.pop(name)
    assert all(f.bic - best.bic > 10 for f in fits.values()), [(f.form, f.bic - best.bic) for f in fits.values()]
    assert best.d_bic < -10 and best.rms == pytest.approx(0.05, rel=0.2)
    assert list(best.params.values()) == pytest.approx(ALTERNATIVE_TRUTHS[name], rel=0.15, abs=0.05)


def test_compare_forms_on_the_leinhardt_stewart_law(tmp_path):
    """Runs drawn from Leinhardt & Stewart's (2012) law, 1 - x/2 below 1.8 and 0.1 (x/1.8)^-1.5
    above: it beats Eq. (23) and the logistic clearly and recovers C, eta; the linear law with a
    free break is the same law at x_b = 1.8 (continuous there), so it fits as well."""
    from breakups.summary import read_summary
    from fits.derive import compare_forms

    s = read_summary(synthetic_summary(tmp_path / "summary.csv", Sevecek2017Coefficients(), 0.05))
    x = s["q_eff_ratio"]
    truth = np.where(x < 1.8, 1 - x / 2, 0.1 * (x / 1.8) ** -1.5)
    s["m_lr"] = truth * 10 ** np.random.default_rng(2).normal(0, 0.05, x.size) * (1 + (s["d_proj"] / s["d_pb"]) ** 3)
    fits = {f.form: f for f in compare_forms(s, quantities=("m_lr",))}
    ls = fits["leinhardt_stewart2012"]
    assert ls.d_bic < -100 and fits["logistic_v"].bic - ls.bic > 10
    assert ls.params["C"] == pytest.approx(0.1 * 1.8 ** 1.5, rel=0.1)
    assert ls.params["eta"] == pytest.approx(-1.5, abs=0.1)
    assert abs(fits["linear_break"].bic - ls.bic) < 10
    assert fits["linear_break"].params["x_b"] == pytest.approx(1.8, abs=0.1)


def test_compare_forms_refuses_too_few_runs(tmp_path):
    from breakups.summary import read_summary
    from fits.derive import compare_forms

    s = read_summary(synthetic_summary(tmp_path / "summary.csv", Sevecek2017Coefficients(), 0.05))
    s["m_lf"][4:] = np.nan  # 4 runs left with an M_lf; the broken power law has 5 coefficients
    with pytest.raises(ValueError, match=r"^summary table: m_lf has 4 usable run\(s\); its forms need at least 7") as e:
        compare_forms(s)
    assert "\n" not in str(e.value)
    assert [f.quantity for f in compare_forms(s, quantities=("m_lr", "q"))][-1] == "q"  # the others still work
    s["m_lf"][:] = -1.0  # no positive masses: nothing to take the log10 of
    with pytest.raises(ValueError, match="m_lf has 0 usable"):
        compare_forms(s, quantities=("m_lf",))
    with pytest.raises(ValueError, match="unknown quantity 'c'"):
        compare_forms(s, quantities=("c",))


def test_sweep_compare_forms_command(tmp_path, capsys):
    """``breakups sweep -o DIR --compare-forms`` prints the table for the runs in DIR, runs and
    draws nothing; a quantity with too few runs gets one line saying so."""
    from breakups.cli import main
    from breakups.summary import COLUMNS, read_summary, write_summary

    out = tmp_path / "sweep"
    out.mkdir()
    path = synthetic_summary(out / "summary.csv", Sevecek2017Coefficients(), 0.05)
    assert main(["sweep", "-o", str(out), "--compare-forms"]) == 0
    printed = capsys.readouterr().out
    assert "forms fitted to" in printed and "dBIC" in printed and "not compared" not in printed
    assert printed.count("sevecek2017_eq2") == 3 and "leinhardt_stewart2012" in printed
    assert sorted(p.name for p in out.iterdir()) == ["summary.csv"]  # nothing drawn
    s = read_summary(path)
    s["m_lf"][3:] = np.nan
    write_summary(path, [{k: s[k][i].item() for k in COLUMNS} for i in range(s["name"].size)])
    assert main(["sweep", "-o", str(out), "--compare-forms"]) == 0
    printed = capsys.readouterr().out
    assert "not compared: " in printed and "m_lf has 3 usable run(s)" in printed and "linear_logx_v" in printed
    assert main(["sweep", "-o", str(tmp_path / "none"), "--compare-forms"]) == 2
    assert "not a sweep directory" in capsys.readouterr().err


def test_sweep_report_command(tmp_path, capsys):
    """``breakups sweep -o DIR --report`` prints every run and the refitted coefficients next to
    the paper's; on runs made from the paper's relation, they fall inside its stated ranges."""
    from breakups.cli import main
    from fits.relations import SEVECEK2017_RANGES

    out = tmp_path / "sweep"
    out.mkdir()
    synthetic_summary(out / "summary.csv", Sevecek2017Coefficients(), 0.02)
    assert main(["sweep", "-o", str(out), "--report"]) == 0
    printed = capsys.readouterr().out
    rows = [line for line in printed.splitlines() if line.startswith(("| d", "| broken"))]
    assert len(rows) == 125 + 1 and "| failed |" in rows[-1]  # the 125 runs and the failed one
    coefficients = {line.split(" | ")[0][2:]: line for line in printed.splitlines()
                    if line.split(" | ")[0][2:] in SEVECEK2017_RANGES}
    assert sorted(coefficients) == sorted(SEVECEK2017_RANGES)
    assert all(line.endswith("| yes |") for line in coefficients.values()), coefficients
    assert coefficients["q_v"].endswith("| 125 | yes |")  # M_lr: only the runs with a largest remnant
    assert sorted(p.name for p in out.iterdir()) == ["summary.csv"]  # nothing drawn


def test_coefficient_table_marks_what_was_not_fitted():
    from fits.derive import coefficient_table

    x, v = np.logspace(-2, 1, 10), np.full(10, 5e3)
    table = coefficient_table(refit_sevecek2017(x, v, slope=Sevecek2017().slope(x, v) - 0.5))
    lines = {line.split(" | ")[0][2:]: line for line in table.splitlines()[2:]}
    assert "paper's (not fitted)" in lines["lr_a"] and "| 10 |" in lines["q_v"]


def test_unresolved_largest_fragments_are_left_out_of_eq24(tmp_path):
    """A sweep's grid.toml gives its resolution: runs whose largest fragment has fewer than 8
    target particles (M_lf/M_pb < 8 / n_target) are left out of the M_lf fit, so that they do
    not pull Eq. (24) onto the one-particle floor; lf_floor=None keeps them."""
    from fits.derive import derive_from_summary, resolution_floor
    from breakups.summary import COLUMNS, read_summary, write_summary

    truth = Sevecek2017Coefficients()
    path = synthetic_summary(tmp_path / "summary.csv", truth, 0.02)
    s = read_summary(path)
    floor_value = 1e-3
    low = s["m_lf"] < floor_value
    assert 10 < np.count_nonzero(low) < 100
    s["m_lf"][low] = 1e-4  # what an N = 1e4 run gives: one particle
    write_summary(path, [{k: s[k][i].item() for k in COLUMNS} for i in range(s["name"].size)])
    assert resolution_floor(path) is None  # no grid.toml yet
    polluted = derive_from_summary(path)
    (tmp_path / "grid.toml").write_text("[grid]\nd_pb = 10\n[run]\nn_target = 8000\n")
    assert resolution_floor(path) == pytest.approx(floor_value)
    clean = derive_from_summary(path)
    assert clean.n_points["largest_fragment"] == polluted.n_points["largest_fragment"] - np.count_nonzero(low)
    for name in ("lf_a", "lf_b", "lf_c"):
        assert getattr(clean.relation.coefficients, name) == pytest.approx(getattr(truth, name), rel=0.25), name
    assert any(abs(getattr(polluted.relation.coefficients, n) / getattr(truth, n) - 1) > 0.25
               for n in ("lf_a", "lf_b", "lf_c"))  # the floor pulls the unfloored fit off
    assert derive_from_summary(path, lf_floor=None).relation.coefficients == polluted.relation.coefficients


def _at_another_resolution(directory, summary, n_target, names, dex=0.0, dq=0.0):
    """The runs ``names`` of ``summary`` again, in a sweep directory of n_target: masses moved by
    ``dex``, q by ``dq``; the last of them failed there."""
    from breakups.summary import COLUMNS, read_summary, write_summary

    s = read_summary(summary)
    rows = [{k: s[k][i].item() for k in COLUMNS} for i in range(s["name"].size) if s["name"][i] in names]
    for r in rows:
        r.update(m_lr=r["m_lr"] * 10 ** dex, m_lf=r["m_lf"] * 10 ** dex, q=r["q"] + dq)
        if r["name"] == names[-1]:
            r["status"] = "failed"
    directory.mkdir()
    write_summary(directory / "summary.csv", rows)
    (directory / "grid.toml").write_text(f"[run]\nn_target = {n_target}\n")
    return directory / "summary.csv"


def test_resolution_shifts_match_runs_by_name_and_measure_the_move(tmp_path):
    """The resolution error bars: each run finished in both sweeps, its M_lr and M_lf moved by
    log10(other / ours) [dex] and q by other - ours; a run failed on either side is left out, a
    same-named run of another scene is an error."""
    from fits.derive import resolution_shifts, resolution_table, sweep_resolution

    low = synthetic_summary(tmp_path / "summary.csv", Sevecek2017Coefficients(), 0.02)
    (tmp_path / "grid.toml").write_text("[run]\nn_target = 10000\n")
    names = ["d293.0_v5000.0_phi45.0", "d1848.0_v5000.0_phi45.0", "d736.0_v3000.0_phi15.0"]
    high = _at_another_resolution(tmp_path / "high", low, 100_000, names, dex=-0.125, dq=-0.5)
    assert sweep_resolution(low) == 10_000 and sweep_resolution(high) == 100_000
    shifts = resolution_shifts(low, high)
    assert [r["name"] for r in shifts] == names[:2]  # names[2] failed at 1e5
    for r in shifts:
        assert r["m_lr_shift"] == pytest.approx(-0.125) and r["m_lf_shift"] == pytest.approx(-0.125)
        assert r["q_shift"] == pytest.approx(-0.5) and r["m_lr_other"] == pytest.approx(r["m_lr"] * 10 ** -0.125)
    assert not any(r["m_lf_unresolved"] for r in shifts)
    (tmp_path / "high" / "grid.toml").write_text("[run]\nn_target = 100\n")  # floor 8 %: M_lf unresolved
    unresolved = resolution_shifts(low, high)
    assert all(r["m_lf_unresolved"] and np.isnan(r["m_lf_shift"]) for r in unresolved)
    assert "| unresolved |" in resolution_table(low, high) and "m_lf: no run has it at both" in resolution_table(low, high)
    (tmp_path / "high" / "grid.toml").write_text("[run]\nn_target = 100000\n")
    table = resolution_table(low, high)
    assert table.startswith(f"From N = 1e4 ({low}) to N = 1e5 ({high}), 2 runs in both:")
    assert table.count("| -0.12 |") == 4 and table.count("| -0.50 |") == 2
    assert table.endswith("RMS shift: m_lr 0.12 dex (2 runs), m_lf 0.12 dex (2 runs), q 0.50 (2 runs)")
    other = _at_another_resolution(tmp_path / "other", low, 100_000, names[:1] + ["none"])
    text = other.read_text().replace("5000.0,45.0", "5000.0,60.0", 1)
    other.write_text(text)
    with pytest.raises(ValueError, match="has phi = 60, .* has 45: not the same scene"):
        resolution_shifts(low, other)
    with pytest.raises(ValueError, match="no finished run in common"):
        resolution_shifts(low, _at_another_resolution(tmp_path / "none", low, 100_000, names[2:]))


def test_sweep_report_and_fig4_against_another_resolution(tmp_path, capsys):
    """``breakups sweep -o DIR --report --against DIR2`` adds the resolution table; --plot-only
    of a directory that holds only its summary (as docs/grids/ does) draws fig4.png, with DIR2's
    runs as stars, and says why Fig. 1 is not drawn."""
    from breakups.cli import main

    out = tmp_path / "low"
    out.mkdir()
    low = synthetic_summary(out / "summary.csv", Sevecek2017Coefficients(), 0.02)
    (out / "grid.toml").write_text("[run]\nn_target = 10000\n")
    names = ["d293.0_v5000.0_phi45.0", "d1848.0_v5000.0_phi45.0"]
    _at_another_resolution(tmp_path / "high", low, 100_000, names + ["none"], dex=0.25)
    assert main(["sweep", "-o", str(out), "--report", "--against", str(tmp_path / "high")]) == 0
    printed = capsys.readouterr().out
    assert "| d1848.0_v5000.0_phi45.0 | " in printed and "2 runs in both" in printed
    assert "RMS shift: m_lr 0.25 dex (2 runs)" in printed
    assert main(["sweep", "-o", str(out), "--plot-only", "--against", str(tmp_path / "high")]) == 0
    printed = capsys.readouterr().out
    assert "fig1 not drawn: 125 finished run(s) have no catalog" in printed
    assert sorted(p.name for p in out.iterdir()) == ["fig4.png", "grid.toml", "summary.csv"]
    assert main(["sweep", "-o", str(out), "--report", "--against", str(tmp_path / "absent")]) == 2
    assert "--against: " in capsys.readouterr().err


def test_the_documented_grids_reproduce_from_their_summaries(shared_data, tmp_path):
    """docs/grid.md's numbers come from the sweep directories kept in docs/grids/: the refitted
    Eq. (23) and (21) coefficients, the 1e4 -> 1e5 shifts of M_lr and the distances of Fig. 4
    to the paper's digitised points, to the digits the page quotes."""
    from pathlib import Path

    from fits.derive import derive_from_summary, plot_summary, resolution_shifts

    grids = Path(__file__).resolve().parents[1] / "docs" / "grids"
    k = derive_from_summary(grids / "g1e4" / "summary.csv").relation.coefficients
    assert (round(k.lr_a, 4), round(k.lr_b, 3), round(k.q_v, 3)) == (0.2902, 1.433, 1.019)
    shifts = {r["name"]: r for r in resolution_shifts(grids / "g1e4" / "summary.csv", grids / "g1e5s" / "summary.csv")}
    assert {n: round(shifts[n]["m_lr_shift"], 2) for n in ("d0.736_v5_phi45", "d1.166_v5_phi45", "d1.848_v5_phi45")} \
        == {"d0.736_v5_phi45": -0.12, "d1.166_v5_phi45": 0.12, "d1.848_v5_phi45": -0.14}
    folder = shared_data("sevecek2017_Fig4_Mlr.dat").parent
    distances = plot_summary(grids / "g1e4" / "summary.csv", tmp_path / "fig4.png", digitised=folder)
    assert {c: round(d, 3) for c, d in distances.items()} == {"m_lr": 0.297, "m_lf": 0.724, "q": 2.565}
