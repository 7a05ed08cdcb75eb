"""The foster and taa models from Python: derivatives against central differences, numbers
against the command line's, every input form, and the refusals."""

import csv
import math
import subprocess

import numpy as np
import pytest

import neolung
from conftest import REPO, run_json


def test_taa_sensitivities_are_the_derivatives_of_its_simulations():
    t = np.arange(1, 201) * 0.01
    m = neolung.Model("baseline", model="taa", rtol=1e-11, atol=1e-11)
    s = m.sensitivities(t, params=["mrc", "Pfrac", "vab"])
    assert s.sy.shape == (200, 3, 4) and s.sx.shape == (200, 3, 5)
    assert s.state_names == ["Vdot", "Pel", "Vc", "Pve", "Vrc"]
    for j, name in enumerate(s.parameter_names):
        v = s.parameter_values[j]
        for h in (1e-3, 1e-4):
            step = h * abs(v)
            up = neolung.Model("baseline", model="taa", set={name: v + step}, rtol=1e-12, atol=1e-12).simulate(t)
            down = neolung.Model("baseline", model="taa", set={name: v - step}, rtol=1e-12, atol=1e-12).simulate(t)
            for exact, plus, minus in ((s.sy[:, j, :], up.y, down.y), (s.sx[:, j, :], up.x, down.x)):
                fd = (plus - minus) / (2 * step)
                scale = np.abs(fd).max(axis=0) + 1e-6 * np.abs(plus).max(axis=0)
                assert np.all(np.abs(exact - fd).max(axis=0) <= 2e-4 * scale), (name, h)


def test_more_than_one_dual_solve_of_parameters_at_once():
    t = np.arange(1, 101) * 0.02
    m = neolung.Model("treated-cpap2", model="foster")
    every = m.sensitivities(t)
    assert len(every.parameter_names) == 21  # c_w = 0 left out of the default
    part = m.sensitivities(t, params=every.parameter_names[-3:])
    np.testing.assert_allclose(every.sy[:, -3:, :], part.sy, rtol=1e-6,
                               atol=1e-9 * np.abs(part.sy).max())


def test_breaths_equal_the_cli(cli):
    py = neolung.Model("preterm", model="taa").breaths()
    sh = run_json(cli, "simulate", "--model", "taa", "--scenario", "preterm")["breaths"]
    assert len(py) == len(sh) == 8
    for a, b in zip(py, sh):
        for k in ("VT", "VE", "PIF", "Ppl_swing", "EELV", "phase"):
            assert a[k] == pytest.approx(b[k], rel=1e-12), k
    assert 90 < py[-1]["phase"] < 180


def test_identify_and_scenarios_equal_the_cli(cli):
    py = neolung.identify(model="foster")
    sh = run_json(cli, "identify", "--model", "foster")
    assert py["mu_est"] == sh["mu_est"] and py["model"] == "foster"
    for a, b in zip(py["scenarios"], sh["scenarios"]):
        assert a["subset"] == b["subset"]
        names = sorted(a["composite"])
        np.testing.assert_allclose([a["composite"][n] for n in names],
                                   [b["composite"][n] for n in names], rtol=1e-12)
    for model in ("lung", "foster", "taa"):
        assert neolung.scenarios(model) == run_json(cli, "scenarios", "--model", model)


def test_pseudo_data_fit_equals_the_cli(cli):
    py = neolung.Model("baseline", model="taa").pseudo_fit(["Amus", "mrc", "Pfrac"], seed=3)
    sh = run_json(cli, "fit", "--model", "taa", "--scenario", "baseline", "--params",
                  "Amus,mrc,Pfrac", "--noise", "0.01", "--seed", "3")
    assert py.converged and sh["converged"]
    for p in sh["params"]:
        assert py.estimate[p["name"]] == pytest.approx(p["estimate"], rel=1e-10)
        assert py.std_error[p["name"]] == pytest.approx(p["std_error"], rel=1e-8)
    for name, truth in (("Amus", 4.4), ("mrc", 0.4), ("Pfrac", 0.52)):
        assert abs(py.estimate[name] - truth) < 4 * py.std_error[name]


def test_a_recording_fits_alike_as_file_dict_and_dataframe(cli, tmp_path):
    sim = tmp_path / "sim.csv"
    subprocess.run([cli, "simulate", "--model", "foster", "--scenario", "deficient-cpap6",
                    "--set", "Amus=2.0", "--csv", str(sim)], check=True, capture_output=True, cwd=REPO)
    with open(sim) as fh:
        rows = list(csv.DictReader(fh))
    cols = {k: np.array([float(r[c]) for r in rows]) for k, c in (("t", "t"), ("flow", "Vdot"), ("ppl", "Ppl"))}
    rec = tmp_path / "rec.csv"
    with open(rec, "w") as fh:
        fh.write("t,flow,ppl\n")
        for i in range(len(cols["t"])):
            fh.write(f"{float(cols['t'][i])!r},{float(cols['flow'][i])!r},{float(cols['ppl'][i])!r}\n")
    m = neolung.Model("deficient-cpap6", model="foster")
    fits = [m.fit(rec, params=["Amus"]), m.fit(cols, params=["Amus"])]
    pd = pytest.importorskip("pandas")
    fits.append(m.fit(pd.DataFrame(cols), params=["Amus"]))
    for f in fits:
        assert f.estimate["Amus"] == pytest.approx(2.0, rel=1e-6)
        assert f.estimate["Amus"] == pytest.approx(fits[0].estimate["Amus"], rel=1e-12)
    with pytest.raises(ValueError, match="required column.*flow"):
        m.fit({"t": cols["t"], "Vdot": cols["flow"]}, params=["Amus"])
    # A parameter that was not fitted has no profile.
    with pytest.raises(ValueError, match="RR is not fitted"):
        fits[0].profile("RR")


def test_profiles_equal_the_clis_and_bracket_the_estimate(cli):
    args = ["--model", "taa", "--scenario", "baseline", "--params", "Amus,Pfrac", "--noise",
            "0.01", "--seed", "3", "--profile-params", "Pfrac"]
    expect = run_json(cli, "profile", *args)["profiles"][0]
    f = neolung.Model("baseline", model="taa").pseudo_fit(["Amus", "Pfrac"], noise=0.01, seed=3)
    p = f.profile("pfrac")["Pfrac"]
    assert p.interval == pytest.approx((expect["profile_low"], expect["profile_high"]), rel=1e-10)
    lo, hi = p.interval
    est, se = f.estimate["Pfrac"], f.std_error["Pfrac"]
    assert lo < est < hi
    # Nearly linear here: the profile interval is close to Wald's ±1.96 SE.
    assert hi - lo == pytest.approx(2 * 1.959964 * se, rel=0.05)


def test_gsa_with_a_box_and_levels_equals_the_cli(cli, tmp_path):
    box = tmp_path / "box.csv"
    box.write_text("name,lower,upper\nAmus,3,5\nPfrac,0.3,0.7\n")
    sh = run_json(cli, "gsa", "--model", "taa", "--scenario", "baseline", "--method", "morris",
                  "--box", str(box), "--levels", "60", "--trajectories", "5")["scenarios"][0]
    py = neolung.gsa("baseline", method="morris", trajectories=5, model="taa", levels=60,
                     box={"Amus": (3, 5), "Pfrac": (0.3, 0.7)})
    assert py["phase"]["names"] == ["Amus", "Pfrac"]
    expect = [q for q in sh["morris"]["quantities"] if q["name"] == "phase"][0]
    np.testing.assert_allclose(py["phase"]["mu_star"], [i["estimate"] for i in expect["mu_star"]],
                               rtol=1e-12)
    # Names in any case come back as the table spells them, and params selects from the box.
    one = neolung.gsa("baseline", method="morris", trajectories=5, model="taa", levels=60,
                      box={"amus": (3, 5), "PFRAC": (0.3, 0.7)}, params="pfrac")
    assert one["phase"]["names"] == ["Pfrac"]
    with pytest.raises(ValueError, match="k is not in the box"):
        neolung.gsa("baseline", method="morris", model="taa", box={"Amus": (3, 5)}, params="k")


@pytest.mark.parametrize("model,scenario,params", [("foster", "treated-cpap0", "k,TLC,Amus"),
                                                    ("lung", "low-cpap", "Amus,dw")])
def test_the_repeated_local_analysis_equals_the_cli(cli, model, scenario, params):
    sh = run_json(cli, "gsa", "--model", model, "--scenario", scenario, "--method", "local",
                  "--points", "4", "--params", params, "--seed", "5")["scenarios"][0]["local"]
    py = neolung.gsa(scenario, method="local", points=4, params=params, model=model, seed=5)
    assert py.raw["local"] == sh
    local = py.local
    assert local["names"] == params.split(",") and local["points"] == 4
    assert local["ranks"].shape == (3 if model == "foster" else 2, 4 - local["failed"])
    # Each point ranks the parameters 1..d.
    assert sorted(local["ranks"][:, 0]) == list(range(1, len(local["names"]) + 1))
    assert len(py) == 0  # no estimator was asked for
    assert neolung.gsa(scenario, method="sobol", samples=16, bootstrap=10, params=params,
                       model=model).local is None
    with pytest.raises(ValueError, match="points"):
        neolung.gsa(scenario, method="local", points=0, model=model)


def test_dgsm_of_another_model_equals_the_cli(cli):
    sh = run_json(cli, "gsa", "--model", "taa", "--scenario", "baseline", "--method", "dgsm",
                  "--params", "Amus,mrc", "--samples", "8")["scenarios"][0]
    py = neolung.gsa("baseline", method="dgsm", samples=8, model="taa", params=["Amus", "mrc"])
    assert sorted(py["VT"]["names"]) == ["Amus", "mrc"]
    expect = [q for q in sh["dgsm"]["quantities"] if q["name"] == "VT"][0]
    np.testing.assert_allclose(py["VT"]["vi"], [i["estimate"] for i in expect["nu"]], rtol=1e-12)
    assert (py["VT"]["vi"] > 0).all()


def test_refusals_name_the_problem():
    with pytest.raises(ValueError, match="unknown model 'pig'"):
        neolung.Model("baseline", model="pig")
    with pytest.raises(ValueError, match="Pfrac"):
        neolung.Model("baseline", model="taa", set={"Pfrac": 1.5})
    with pytest.raises(ValueError, match="no parameter named 'beta'"):
        neolung.Model("treated-cpap0", model="foster", set={"beta": 0.1})
    with pytest.raises(ValueError, match="no published P_el"):
        neolung.Model("baseline", model="taa", initial_pel="published")
    with pytest.raises(ValueError, match="unknown scenario"):
        neolung.Model("high-none", model="taa")
    with pytest.raises(ValueError, match="Apic = 0"):
        neolung.Model("preterm", model="taa").sensitivities([0.5, 1.0], params=["Apic"])
    with pytest.raises(ValueError, match="leave RR out of the box"):
        neolung.gsa("baseline", method="dgsm", model="taa", samples=4)


@pytest.mark.parametrize("model,scenario", [("foster", "treated-cpap0"), ("taa", "baseline")])
def test_an_initial_pel_starts_the_solve_there(model, scenario):
    balance = neolung.Model(scenario, model=model)
    assert neolung.Model(scenario, model=model, initial_pel="frc").initial_pel == balance.initial_pel
    m = neolung.Model(scenario, model=model, initial_pel=2.5)
    assert m.initial_pel == 2.5
    sim = m.simulate([0.0, 0.5])
    assert sim.x[0, m.state_names.index("Pel")] == 2.5
    # The fixed start has no derivative: ∂P_el(0)/∂k = 0, while the balance's is not.
    pel = m.state_names.index("Pel")
    assert m.sensitivities([0.0], params=["k"]).sx[0, 0, pel] == 0.0
    assert balance.sensitivities([0.0], params=["k"]).sx[0, 0, pel] != 0.0


def test_other_models_breathe_and_are_fitted_breath_by_breath_as_the_cli(cli, tmp_path):
    rec = tmp_path / "taa.csv"
    subprocess.run([cli, "simulate", "--model", "taa", "--scenario", "baseline", "--breathing",
                    "variable", "--t-end", "8", "--noise", "0.01", "--seed", "2", "--recording",
                    str(rec)], check=True, capture_output=True, cwd=REPO)
    params = ["Apic", "Rum", "mrc", "k"]
    sh = run_json(cli, "fit", "--model", "taa", "--scenario", "baseline", "--breathing", "detect",
                  "--data", str(rec), "--params", ",".join(params))
    m = neolung.Model("baseline", model="taa")
    py = m.fit(rec, params=params, breathing="detect")
    assert py.converged and sh["model"] == "taa"
    for p in sh["params"]:
        assert py.estimate[p["name"]] == pytest.approx(p["estimate"], rel=1e-10)
        assert py.std_error[p["name"]] == pytest.approx(p["std_error"], rel=1e-8)
    # What inductance plethysmography records: flow and the bands, as columns.
    with open(rec) as fh:
        rows = list(csv.DictReader(fh))
    bands = {k: np.array([float(r[k]) for r in rows]) for k in ("t", "flow", "vrc", "vab")}
    f = m.fit(bands, params=params, breathing="detect")
    assert f.converged and f.raw["observables"] == ["Vdot", "Vrc", "Vab"]
    for name, truth in (("Apic", 1.0), ("Rum", 20.0), ("mrc", 0.4), ("k", 0.05)):
        assert abs(f.estimate[name] - truth) < 3 * f.std_error[name]
    low, high = f.profile("Apic")["Apic"].interval
    assert low < f.estimate["Apic"] < high
    sim = neolung.Model("treated-cpap0", model="foster").simulate(
        np.linspace(0, 4, 401), breathing="variable", seed=3)
    assert sim.onsets[0] <= 0.0 and len(sim.amplitudes) >= 4
    assert sim.y.shape == (401, 2) and sim.y[:, 0].max() > 0  # V̇ and P_pl
    with pytest.raises(ValueError, match="no default parameters"):
        m.fit(rec, breathing="detect")


def test_identify_of_any_model_takes_scenarios_and_subsets(cli):
    py = neolung.identify(["baseline", "preterm"], subsets="all", model="taa")
    sh = run_json(cli, "identify", "--model", "taa", "--scenario", "baseline,preterm",
                  "--subset", "all")
    assert [s["scenario"] for s in py["scenarios"]] == ["baseline", "preterm"]
    assert py["subsets"] == sh["subsets"] and py["mu_est"] == sh["mu_est"]
    for s in py["subsets"]:
        assert s["correlation"]["max_correlation"] <= 0.95
    with pytest.raises(ValueError, match="unknown"):
        neolung.identify(model="horse")


def test_every_model_takes_every_method(cli):
    # The lung's breath quantities are its simulation's breaths once breathing is periodic
    # (the first starts at the published P_el(0)), up to their grids (0.01 s against T/1000).
    lung = neolung.Model("low-none")
    sh = run_json(cli, "simulate", "--scenario", "low-none")
    pairs = list(zip(lung.breaths(), sh["breaths"]))
    assert len(pairs) == 5
    for py, b in pairs[1:]:
        assert py["VT"] == pytest.approx(b["tidal_volume_ml"], rel=1e-3)
        assert py["EELV"] == pytest.approx(b["eelv_ml"], rel=1e-3)
    # The lung's pseudo-data fit is the command line's, to the bit's neighbourhood.
    f = lung.pseudo_fit("gamma,Amus", noise=0.02, seed=4)
    sh = run_json(cli, "fit", "--scenario", "low-none", "--params", "gamma,Amus", "--noise",
                  "0.02", "--seed", "4")
    for p in sh["params"]:
        assert f.estimate[p["name"]] == pytest.approx(p["estimate"], rel=1e-10)
    # foster: start values by name (the others at the model's values) as `--start NAME=VALUE`,
    # and bounds by name.
    m = neolung.Model("treated-cpap4", model="foster")
    f = m.pseudo_fit(["Amus", "k"], start={"Amus": 1.6}, bounds={"k": (0.03, 0.2)}, seed=5)
    assert f.start == {"Amus": 1.6, "k": m.parameter_values(["k"])["k"]}
    assert f.bounds["k"] == (0.03, 0.2)
    sh = run_json(cli, "fit", "--model", "foster", "--scenario", "treated-cpap4", "--params",
                  "Amus,k", "--start", "Amus=1.6", "--noise", "0.01", "--seed", "5")
    assert sh["params"][1]["lower"] != 0.03  # the command line's default bounds, not these
    g = m.pseudo_fit(["Amus", "k"], start={"Amus": 1.6}, seed=5)
    for p in sh["params"]:
        assert g.estimate[p["name"]] == pytest.approx(p["estimate"], rel=1e-10)
    # volume=True observes every recordable signal, the volume among them, for every model.
    assert neolung.Model("treated-cpap4", model="foster", volume=True).observable_names[-1] \
        == neolung.Model("low-none", volume=True).observable_names[-1]
    # Pseudo-data lie on the model's window: another one is refused, not ignored.
    with pytest.raises(ValueError, match="window applies to a recording"):
        m.fit(None, params=["Amus"], window=(2.0, 4.0))


def test_identifiability_equals_the_clis_and_names_what_would_fix_it(cli):
    expect = run_json(cli, "fit", "--scenario", "high-none", "--noise", "0.02", "--seed", "2019",
                      "--identifiability")["identifiability"]
    f = neolung.Model("high-none").pseudo_fit(noise=0.02, seed=2019)
    v = f.identifiability()
    assert v.classes == {p["name"]: p["class"] for p in expect["params"]}
    assert v.classes["gamma"] != "identifiable" and v.classes["dw"] == "identifiable"
    for got, want in zip(v.params, expect["params"]):
        assert (got["combination"] is None) == (want["combination"] is None)
        if want["combination"]:
            assert got["combination"]["terms"][1][1] == pytest.approx(want["combination"]["terms"][1][1], rel=1e-9)
            assert got["held"]["identifiable"] == want["held"]["identifiable"]
    pytest.importorskip("pandas")
    df = v.to_dataframe()
    assert list(df.index) == f.names and df.loc["gamma", "combination"].startswith("gamma · k^")
    fixes = v.remedies_dataframe()
    assert fixes.index[0] == "as fitted" and not fixes.loc["as fitted", "fixes"]
    assert fixes.loc["+ high-cpap", "fixes"]
    with pytest.raises(ValueError, match="must be > 0"):
        f.identifiability(max_relative_width=0)


def test_simultaneous_profiles_equal_the_clis(cli):
    args = ("profile", "--scenario", "low-cpap", "--params", "gamma,Amus", "--noise", "0.02",
            "--seed", "2019", "--identifiability")
    expect = run_json(cli, *args, "--simultaneous")
    f = neolung.Model("low-cpap").pseudo_fit(params=["gamma", "Amus"], noise=0.02, seed=2019)
    both = f.profile(simultaneous=True)
    assert both["gamma"].threshold == pytest.approx(-2.0 * math.log(0.05), rel=1e-12)
    for p in expect["profiles"]:
        assert both[p["name"]].interval == pytest.approx((p["profile_low"], p["profile_high"]), rel=1e-9)
        assert f.profile()[p["name"]].threshold == pytest.approx(3.841458820694124, rel=1e-12)
    v = f.identifiability(simultaneous=True)
    assert v.threshold == pytest.approx(expect["identifiability"]["threshold"], rel=1e-12)
    assert v.classes == {p["name"]: p["class"] for p in expect["identifiability"]["params"]}
