"""Python's numbers against the command line's, computed by the neolung binary in another
process: sensitivities to 1e-9 relative, fits to 1e-8, and the analyses' results."""

import csv
import subprocess

import numpy as np
import pytest

import neolung
from conftest import REPO, run_json


def read_matrix(path):
    with open(path) as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], rows[1:]
    return header[2:], np.array([[float(v) for v in r[2:]] for r in body])


def test_scaled_sensitivities_equal_the_cli(cli, tmp_path):
    for method in ("ad", "fd"):
        out = tmp_path / method
        subprocess.run([cli, "sensitivity", "--scenario", "low-grunt", "--method", method,
                        "--out", str(out)], check=True, capture_output=True, cwd=REPO)
        names, expect = read_matrix(out / "low-grunt" / "sensitivity.csv")
        s = neolung.Model("low-grunt").sensitivities(np.arange(0, 401) * 0.01, method=method)
        assert s.parameter_names == names
        got = s.scaled()
        assert got.shape == expect.shape == (400, 20)
        np.testing.assert_allclose(got, expect, rtol=1e-9, atol=1e-12 * np.abs(expect).max())


def test_fit_equals_the_cli(cli, recording):
    expect = run_json(cli, "fit", "--scenario", "high-none", "--data", str(recording))
    f = neolung.Model("high-none").fit(recording)
    assert f.converged == expect["converged"]
    assert f.names == [p["name"] for p in expect["params"]]
    for p in expect["params"]:
        assert abs(f.estimate[p["name"]] - p["estimate"]) <= 1e-8 * abs(p["estimate"])
        assert abs(f.std_error[p["name"]] - p["std_error"]) <= 1e-8 * abs(p["std_error"])
    assert abs(f.cost - expect["cost"]) <= 1e-8 * expect["cost"]
    np.testing.assert_allclose(f.correlation, np.array(expect["correlation"]), rtol=1e-8, atol=1e-10)
    assert f.iterations == expect["iterations"]


def test_breathing_fit_equals_the_cli(cli, tmp_path):
    rec = tmp_path / "variable.csv"
    subprocess.run([cli, "simulate", "--scenario", "high-none", "--t-end", "8",
                    "--breathing", "variable", "--recording", str(rec), "--noise", "0.01",
                    "--seed", "3"], check=True, capture_output=True, cwd=REPO)
    expect = run_json(cli, "fit", "--scenario", "high-none", "--data", str(rec),
                      "--breathing", "detect")
    f = neolung.Model("high-none").fit(rec, breathing="detect")
    assert f.raw["breathing"]["breaths"] == expect["breathing"]["breaths"]
    for p in expect["params"]:
        assert abs(f.estimate[p["name"]] - p["estimate"]) <= 1e-8 * abs(p["estimate"])


def test_identify_equals_the_cli(cli):
    expect = run_json(cli, "identify")
    got = neolung.identify()
    assert got["mu_est"] == expect["mu_est"] and got["mu_sens"] == expect["mu_sens"]
    for a, b in zip(got["scenarios"], expect["scenarios"]):
        assert a["rank"] == b["rank"] and a["subset"] == b["subset"]
        for name, v in b["composite"].items():
            assert abs(a["composite"][name] - v) <= 1e-9 * abs(v)


def test_gsa_equals_the_cli(cli):
    args = ["--scenario", "low-cpap", "--method", "morris,dgsm", "--trajectories", "6",
            "--samples", "8", "--bootstrap", "50", "--params", "gamma,k,Amus", "--seed", "4"]
    expect = run_json(cli, "gsa", *args)["scenarios"][0]
    got = neolung.gsa("low-cpap", method="morris,dgsm", trajectories=6, samples=8, bootstrap=50,
                      params=["gamma", "k", "Amus"], seed=4)
    for q in expect["morris"]["quantities"]:
        rd = got[q["name"]]
        assert rd["names"] == ["gamma", "k", "Amus"]
        np.testing.assert_allclose(rd["mu_star"], [m["estimate"] for m in q["mu_star"]], rtol=1e-12)
        np.testing.assert_allclose(rd["sigma"], q["sigma"], rtol=1e-12)
    for q in expect["dgsm"]["quantities"]:
        np.testing.assert_allclose(got[q["name"]]["vi"], [m["estimate"] for m in q["nu"]], rtol=1e-12)


def test_gsa_over_a_box_with_levels_equals_the_cli(cli, tmp_path):
    box = tmp_path / "box.csv"
    box.write_text("name,lower,upper\nAmus,1.2,2.6\ngamma,0.2,0.6\nk,0.02,0.06\n")
    args = ["--scenario", "low-cpap", "--method", "morris,dgsm", "--trajectories", "5",
            "--samples", "8", "--bootstrap", "30", "--levels", "8", "--box", str(box),
            "--params", "Amus,gamma"]
    expect = run_json(cli, "gsa", *args)["scenarios"][0]
    assert expect["morris"]["options"]["levels"] == 8
    got = neolung.gsa("low-cpap", method="morris,dgsm", trajectories=5, samples=8, bootstrap=30,
                      levels=8, params="Amus,gamma",
                      box={"amus": (1.2, 2.6), "gamma": (0.2, 0.6), "k": [0.02, 0.06]})
    for q in expect["morris"]["quantities"]:
        assert got[q["name"]]["names"] == ["Amus", "gamma"]
        np.testing.assert_allclose(got[q["name"]]["mu_star"], [m["estimate"] for m in q["mu_star"]],
                                   rtol=1e-12)
    for q in expect["dgsm"]["quantities"]:
        np.testing.assert_allclose(got[q["name"]]["vi"], [m["estimate"] for m in q["nu"]], rtol=1e-12)


def test_bad_boxes_are_refused_by_name():
    for box, message in (({"TLC": (20, 40)}, "TLC"), ({"Ks": (-10, -20)}, "Ks needs lower < upper"),
                         ({"Amus": (1, 2), "amus": (1, 3)}, "listed twice"), ({}, "no parameter"),
                         ({"Amus": (1, 2, 3)}, "a pair")):
        with pytest.raises(ValueError, match=message):
            neolung.gsa("low-cpap", method="morris", trajectories=2, box=box)
    with pytest.raises(ValueError, match="k is not in the box"):
        neolung.gsa("low-cpap", method="morris", trajectories=2, box={"Amus": (1, 2)}, params="k")
    with pytest.raises(ValueError, match="either range or box"):
        neolung.gsa("low-cpap", box={"Amus": (1, 2)}, range=(0.8, 1.2))
    with pytest.raises(ValueError, match="levels"):
        neolung.gsa("low-cpap", method="morris", trajectories=2, levels=3)


def test_sobol_result_dict():
    r = neolung.gsa("high-cpap", method="sobol", samples=16, bootstrap=20, params="gamma,Amus")
    for name, rd in r.items():
        assert set(rd) >= {"S1", "S1_conf", "ST", "ST_conf", "names"}
        assert rd["S1"].shape == rd["ST"].shape == (2,)
        assert (rd["S1_conf"] >= 0).all()
    df = r.to_df()
    assert {"S1", "ST"} <= set(df.columns)


def test_design_equals_the_cli(cli):
    path = REPO / "examples" / "design" / "candidates.toml"
    expect = run_json(cli, "design", "--candidates", str(path))
    got = neolung.design(path)
    assert [d["name"] for d in got["ranking"]] == [d["name"] for d in expect["ranking"]]
    for a, b in zip(got["designs"], expect["designs"]):
        for name, v in b["relative_se"].items():
            assert (v is None and a["relative_se"][name] is None) or abs(a["relative_se"][name] - v) <= 1e-9 * v


def test_problem_equals_the_cli(cli):
    path = REPO / "examples" / "problem" / "two-conditions.toml"
    expect = run_json(cli, "fit", "--problem", str(path))
    f = neolung.fit_problem(path)
    for p in expect["params"]:
        assert abs(f.estimate[p["name"]] - p["estimate"]) <= 1e-8 * abs(p["estimate"])
    assert [c["id"] for c in f.conditions] == ["none", "cpap"]
    prof = f.profile("gamma")["gamma"]
    assert prof.interval[0] < f.estimate["gamma"] < prof.interval[1]


def test_another_models_problem_equals_the_cli(cli):
    path = REPO / "examples" / "problem" / "foster-two-cpap.toml"
    expect = run_json(cli, "fit", "--problem", str(path))
    f = neolung.fit_problem(path)
    assert f.raw["model"] == expect["model"] == "foster"
    for p in expect["params"]:
        assert f.estimate[p["name"]] == p["estimate"]
    assert [c["scenario"] for c in f.conditions] == ["treated-cpap0", "treated-cpap6"]
    with pytest.raises(ValueError, match="for model foster, not taa"):
        neolung.fit_problem(path, model="taa")


def test_breathing_simulation_equals_the_cli(cli, tmp_path):
    csv_path, breaths = tmp_path / "series.csv", tmp_path / "breaths.csv"
    subprocess.run([cli, "simulate", "--scenario", "low-none", "--breathing", "variable",
                    "--t-end", "12", "--sighs", "6", "--seed", "9", "--csv", str(csv_path),
                    "--breaths-out", str(breaths)], check=True, capture_output=True, cwd=REPO)
    with open(csv_path) as fh:
        rows = list(csv.DictReader(fh))
    sim = neolung.Model("low-none").simulate(np.arange(0, 1201) * 0.01, breathing="variable",
                                             sighs=[6.0], seed=9)
    assert len(rows) == len(sim.t)
    np.testing.assert_allclose(sim.y[:, 1], [float(r["Ppl"]) for r in rows], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(sim.x[:, 2], [float(r["Pel"]) for r in rows], rtol=1e-12, atol=1e-12)
    with open(breaths) as fh:
        marked = list(csv.DictReader(fh))
    # A breath a row: its onset and amplitude (the pattern's onsets end with the last one's end).
    onsets = [float(r["onset"]) for r in marked]
    assert len(sim.onsets) == len(onsets) + 1
    np.testing.assert_array_equal(sim.onsets[:-1], onsets)
    np.testing.assert_array_equal(sim.amplitudes, [float(r["amplitude"]) for r in marked])
    # The marked breaths give the same breathing through the file path, up to the last onset
    # (the file's last breath is the one it ends with).
    again = neolung.Model("low-none").simulate(sim.t, breathing=breaths)
    before = sim.t < onsets[-1]
    np.testing.assert_allclose(again.y[before], sim.y[before], rtol=1e-9, atol=1e-9)


def test_pauses_exclusions_and_losses_equal_the_cli(cli, tmp_path):
    rec, breaths = tmp_path / "paused.csv", tmp_path / "breaths.csv"
    subprocess.run([cli, "simulate", "--scenario", "low-none", "--t-end", "20",
                    "--breathing", "variable", "--pauses", "6.3:4.5", "--recording", str(rec),
                    "--noise", "0.01", "--seed", "5", "--breaths-out", str(breaths)],
                   check=True, capture_output=True, cwd=REPO)
    expect = run_json(cli, "fit", "--scenario", "low-none", "--data", str(rec), "--breathing",
                      "detect", "--exclude", "15,16.5", "--loss", "huber", "--min-apnea", "4")
    f = neolung.Model("low-none").fit(rec, breathing="detect", exclude=[(15, 16.5)],
                                      loss="huber", min_apnea=4)
    assert expect["loss"] == {"name": "huber", "scale": 3.0}
    assert f.raw["breathing"]["breaths"] == expect["breathing"]["breaths"]
    assert f.raw["breathing"]["apneas"] == expect["breathing"]["apneas"]
    assert len(expect["breathing"]["apneas"]) == 1
    assert all(b["amplitude_se"] is None for b in expect["breathing"]["breaths"] if b["excluded"])
    for p in expect["params"]:
        assert abs(f.estimate[p["name"]] - p["estimate"]) <= 1e-8 * abs(p["estimate"])
    # The breaths file marks the paused breath's active duration; Python draws the same pattern.
    with open(breaths) as fh:
        rows = list(csv.DictReader(fh))
    assert len([r for r in rows if r["duration"]]) == 1
    sim = neolung.Model("low-none").simulate(np.arange(0, 2001) * 0.01, breathing="variable",
                                             pauses=[(6.3, 4.5)], seed=5)
    np.testing.assert_array_equal(sim.onsets[:len(rows)], [float(r["onset"]) for r in rows])
    with pytest.raises(ValueError, match="overlaps"):
        neolung.Model("low-none").fit(rec, breathing="detect", exclude=[(3, 5), (4, 6)])
    with pytest.raises(ValueError, match="unknown loss"):
        neolung.Model("low-none").fit(rec, loss="tukey")


def test_edf_recordings_equal_the_cli(cli):
    edf = REPO / "tests" / "data" / "edf" / "lung_variable.edf"
    channels = {"flow": "Flow", "ppl": "Paw-Pes", "volume": "Volume"}
    expect = run_json(cli, "fit", "--scenario", "low-none", "--data", str(edf), "--channels",
                      "flow=Flow,ppl=Paw-Pes,volume=Volume", "--exclude-annotations", "artefact")
    f = neolung.Model("low-none").fit(edf, channels=channels, exclude_annotations="artefact")
    for p in expect["params"]:
        assert abs(f.estimate[p["name"]] - p["estimate"]) <= 1e-8 * abs(p["estimate"])
    b = neolung.Model("low-none").fit(edf, breathing="detect", channels=channels)
    assert len(b.raw["breathing"]["breaths"]) >= 15
    with pytest.raises(ValueError, match="no channel besides the flow"):
        neolung.Model("low-none").fit(REPO / "tests" / "data" / "edf" / "pyedflib_mixed_rates.edf")
    with pytest.raises(ValueError, match="no channel labelled 'Airflow'"):
        neolung.Model("low-none").fit(edf, channels={"flow": "Airflow"})


def test_a_drifting_volume_is_fitted_with_its_baseline_as_the_cli_fits_it(cli, tmp_path):
    rec = tmp_path / "rec.csv"
    subprocess.run([cli, "simulate", "--scenario", "low-none", "--t-end", "8", "--noise", "0.01", "--seed", "3", "--recording", str(rec)],
                   check=True, capture_output=True, cwd=REPO)
    rows = list(csv.reader(open(rec)))
    k = rows[0].index("volume")
    data = {name: np.array([float(r[i]) for r in rows[1:]]) for i, name in enumerate(rows[0])}
    data["volume"] = data["volume"] + 1.5 + 0.5 * data["t"]
    drifting = tmp_path / "drifting.csv"
    with open(drifting, "w") as fh:
        fh.write(",".join(rows[0]) + "\n")
        for i in range(len(rows) - 1):
            fh.write(",".join(repr(float(data[n][i])) for n in rows[0]) + "\n")
    assert k > 0
    expect = run_json(cli, "fit", "--scenario", "low-none", "--data", str(drifting), "--params",
                      "gamma,Amus")
    f = neolung.Model("low-none").fit(data, params="gamma,Amus")
    assert f.names == ["gamma", "Amus", "volume_offset", "volume_drift"]
    for p in expect["params"]:
        assert abs(f.estimate[p["name"]] - p["estimate"]) <= 1e-8 * abs(p["estimate"])
    assert abs(f.estimate["volume_drift"] - 0.5) < 3 * f.std_error["volume_drift"]
    none = neolung.Model("low-none").fit(data, params="gamma,Amus", volume_baseline="none")
    assert none.names == ["gamma", "Amus"]
    b = neolung.Model("low-none").fit(data, breathing="detect", volume_baseline="offset")
    assert b.names[-1] == "volume_offset"
    with pytest.raises(ValueError, match="unknown baseline 'drift'"):
        neolung.Model("low-none").fit(data, volume_baseline="drift")


def linear_exponential_recording(cli, tmp_path):
    """A 10-s linear-exponential recording of low-none (2 % noise, seed 5) made by the CLI."""
    rec = tmp_path / "rec.csv"
    subprocess.run([cli, "simulate", "--scenario", "low-none", "--breathing", "variable",
                    "--waveform", "linear-exponential", "--t-end", "10", "--noise", "0.02",
                    "--seed", "5", "--recording", str(rec)], check=True, capture_output=True,
                   cwd=REPO)
    return rec


def test_a_problem_conditions_auto_waveform_is_the_clis(cli, tmp_path):
    rec = linear_exponential_recording(cli, tmp_path)
    path = tmp_path / "auto.toml"
    path.write_text('params = ["gamma", "k", "Rum", "Rumult", "dw"]\n\n[[condition]]\nid = "a"\n'
                    'scenario = "low-none"\ndata = "rec.csv"\nbreathing = "detect"\n'
                    'waveform = "auto"\n')
    expect = run_json(cli, "fit", "--problem", str(path))
    f = neolung.fit_problem(path)
    b = f.conditions[0]["breathing"]
    assert b["waveform"] == expect["conditions"][0]["breathing"]["waveform"] == "linear-exponential"
    assert [t["chosen"] for t in b["waveforms"]].count(True) == 1
    for p in expect["params"]:
        assert abs(f.estimate[p["name"]] - p["estimate"]) <= 1e-8 * abs(p["estimate"])


def test_the_auto_waveform_is_the_clis(cli, tmp_path):
    rec = linear_exponential_recording(cli, tmp_path)
    expect = run_json(cli, "fit", "--scenario", "low-none", "--data", str(rec), "--breathing",
                      "detect", "--waveform", "auto")
    f = neolung.Model("low-none").fit(rec, breathing="detect", waveform="auto")
    trials = f.raw["breathing"]["waveforms"]
    assert [t["waveform"] for t in trials] == [t["waveform"] for t in expect["breathing"]["waveforms"]]
    assert f.raw["breathing"]["waveform"] == expect["breathing"]["waveform"] == "linear-exponential"
    assert [t["chosen"] for t in trials].count(True) == 1


def test_the_spline_waveform_is_the_clis(cli, tmp_path):
    rec = tmp_path / "rec.csv"
    subprocess.run([cli, "simulate", "--scenario", "low-none", "--breathing", "variable",
                    "--waveform", "half-sine-linear", "--t-end", "8", "--noise", "0.02",
                    "--seed", "6", "--recording", str(rec)], check=True, capture_output=True,
                   cwd=REPO)
    expect = run_json(cli, "fit", "--scenario", "low-none", "--data", str(rec), "--breathing",
                      "detect", "--waveform", "spline:4")
    f = neolung.Model("low-none").fit(rec, breathing="detect", waveform="spline:4")
    b = f.raw["breathing"]
    assert b["waveform"] == expect["breathing"]["waveform"] == "spline:4"
    assert [c["name"] for c in b["spline"]] == ["rise1", "rise2", "fall1", "fall2"]
    for c, e in zip(b["spline"], expect["breathing"]["spline"]):
        assert 0.0 <= c["value"] <= 1.0
        assert abs(c["value"] - e["value"]) <= 1e-8
    with pytest.raises(ValueError, match="a spline needs 2"):
        neolung.Model("low-none").fit(rec, breathing="detect", waveform="spline:1")
