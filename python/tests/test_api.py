"""The Python API on its own: shapes, derivatives against central differences, a fit that finds
a known truth, and every kind of error."""

import math

import numpy as np
import pytest

import neolung

T = np.arange(0, 401) * 0.01  # the paper's grid up to the end of its analysis window


def test_shapes():
    m = neolung.Model("low-cpap")
    assert m.state_names == ["Vdot", "Vc", "Pel", "Pve"]
    assert m.observable_names == ["Vdot", "Ppl"]
    assert "gamma" in m.parameter_names and "Pel0" in m.parameter_names
    sim = m.simulate(T)
    assert (sim.t.shape, sim.x.shape, sim.y.shape) == ((401,), (401, 4), (401, 2))
    s = m.sensitivities(T, params=["gamma", "k", "Amus"])
    assert s.parameter_names == ["gamma", "k", "Amus"]
    assert (s.sx.shape, s.sy.shape) == ((401, 3, 4), (401, 3, 2))
    assert s.scaled().shape == (400, 3)  # 200 samples of V̇ then 200 of P_pl in [2, 4)
    full = m.sensitivities(T)
    assert full.sx.shape == (401, 20, 4) and full.scaled().shape == (400, 20)
    v = neolung.Model("low-cpap", volume=True)
    assert v.observable_names == ["Vdot", "Ppl", "volume"]
    assert v.sensitivities(T, params="k").sy.shape == (401, 1, 3)


def test_simulation_matches_states_of_sensitivities():
    m = neolung.Model("high-grunt")
    sim = m.simulate(T)
    s = m.sensitivities(T, params="k")
    # The same solve to the integrator's tolerance (the dual solve controls its error too).
    np.testing.assert_allclose(s.x, sim.x, rtol=1e-5, atol=1e-6)
    # The first state is V̇ and so is the first observable.
    np.testing.assert_array_equal(sim.x[:, 0], sim.y[:, 0])


def test_parameter_values_and_set():
    m = neolung.Model("high-none", set={"gamma": 0.9, "k": 0.06})
    assert m.parameter_values(["gamma", "k"]) == {"gamma": 0.9, "k": 0.06}
    assert set(m.parameter_values()) == set(m.parameter_names)
    assert neolung.Model("high-none", initial_pel=1.5).initial_pel == 1.5
    assert neolung.Model("high-none", initial_pel="published").initial_pel == 0.954


@pytest.mark.parametrize("name", ["gamma", "k", "Amus", "Rum", "Cve", "Pel0"])
def test_sensitivities_against_central_differences(name):
    """∂y/∂μ and ∂x/∂μ against central differences of tightly solved simulations."""
    tight = dict(rtol=1e-11, atol=1e-11)
    base = neolung.Model("low-grunt", **tight)
    mu = base.parameter_values([name])[name]
    s = base.sensitivities(T, params=[name])
    fd = {}
    for h in (1e-4, 1e-5):
        def solve(v):
            if name == "Pel0":
                return neolung.Model("low-grunt", initial_pel=v, **tight).simulate(T)
            return neolung.Model("low-grunt", set={name: v}, **tight).simulate(T)
        up, down = solve(mu * (1 + h)), solve(mu * (1 - h))
        fd[h] = ((up.y - down.y) / (2 * h * mu), (up.x - down.x) / (2 * h * mu))
    for k in range(2):
        scale = np.abs(s.sy[:, 0, k]).max()
        err = np.abs(s.sy[:, 0, k] - fd[1e-4][0][:, k]).max() / scale
        assert err < 1e-4, f"{name}: ∂y{k} off by {err:.2e} of its scale"
    for k in range(4):
        scale = np.abs(s.sx[:, 0, k]).max()
        if scale == 0:
            continue
        err = np.abs(s.sx[:, 0, k] - fd[1e-4][1][:, k]).max() / scale
        assert err < 1e-4, f"{name}: ∂x{k} off by {err:.2e} of its scale"
    # The two steps agree with each other to the same order: the differences are converged.
    assert np.abs(fd[1e-4][0] - fd[1e-5][0]).max() < 1e-3 * np.abs(fd[1e-4][0]).max()


def test_methods_agree_and_scaled_is_relative():
    m = neolung.Model("high-cpap")
    ad = m.sensitivities(T, params="gamma,k,dw")
    central = m.sensitivities(T, params="gamma,k,dw", method="central")
    assert central.method == "central"
    np.testing.assert_allclose(central.sy, ad.sy, atol=2e-3 * np.abs(ad.sy).max())
    for k in range(4):
        scale = np.abs(ad.sx[:, :, k]).max()
        np.testing.assert_allclose(central.sx[:, :, k], ad.sx[:, :, k], atol=2e-3 * scale)
    # The real solve (FD) and the dual one (AD) step differently: equal to the tolerance.
    np.testing.assert_allclose(central.x, ad.x, atol=1e-5 * np.abs(ad.x).max())
    # Ŝ is μ_j ∂y/∂μ_j / max|y| on the window, observable by observable.
    S = ad.scaled()
    w = (T >= 2.0 - 1e-9) & (T < 4.0 - 1e-9)
    mu = np.array(ad.parameter_values)
    for k in range(2):
        rows = S[k * w.sum():(k + 1) * w.sum()]
        expect = ad.sy[w, :, k] * mu / np.abs(ad.y[w, k]).max()
        np.testing.assert_allclose(rows, expect, rtol=1e-12, atol=1e-14)


def synthetic(scenario, noise, seed, t=np.arange(200, 400) * 0.01, **kw):
    """A recording of `scenario` from `simulate` with additive noise of `noise`·max|y|."""
    sim = neolung.Model(scenario, rtol=1e-10, atol=1e-10, **kw).simulate(t)
    rng = np.random.default_rng(seed)
    y = sim.y + noise * np.abs(sim.y).max(axis=0) * rng.standard_normal(sim.y.shape)
    return {"t": t, "flow": y[:, 0], "ppl": y[:, 1]}


def test_fit_recovers_a_known_truth():
    truth = {"gamma": 0.93, "k": 0.065, "Amus": 1.7}
    data = synthetic("high-none", 0.01, 3, set=truth)
    m = neolung.Model("high-none")
    f = m.fit(data, params=list(truth), start={"gamma": 0.85, "k": 0.08, "Amus": 2.0})
    assert f.converged, f.status
    for n, v in truth.items():
        assert abs(f.estimate[n] - v) < 3 * f.std_error[n], (n, f.estimate[n], f.std_error[n])
        assert f.ci_low[n] < f.estimate[n] < f.ci_high[n]
    assert f.correlation.shape == (3, 3)
    np.testing.assert_allclose(np.diag(f.correlation), 1.0)
    assert 0.005 < f.sigma < 0.02  # the scaled residual SD: the 1 % noise
    d = f.to_dict()
    assert [p["name"] for p in d["params"]] == ["gamma", "k", "Amus"]


def test_fit_inputs_agree(tmp_path):
    data = synthetic("low-none", 0.02, 11)
    path = tmp_path / "rec.csv"
    with open(path, "w") as fh:
        fh.write("t,flow,ppl\n")
        for row in zip(data["t"], data["flow"], data["ppl"]):
            fh.write(",".join(repr(float(v)) for v in row) + "\n")
    m = neolung.Model("low-none")
    a = m.fit(data, params="gamma,k")
    b = m.fit(path, params="gamma,k")
    c = m.fit(str(path), params="gamma,k")
    assert a.estimate == b.estimate == c.estimate
    pd = pytest.importorskip("pandas")
    frame = pd.DataFrame(data)
    assert m.fit(frame, params="gamma,k").estimate == a.estimate
    assert list(a.to_dataframe().index) == ["gamma", "k"]


def test_profile_interval_and_ratio():
    data = synthetic("high-cpap", 0.02, 5)
    f = neolung.Model("high-cpap").fit(data, params="gamma,Amus")
    prof = f.profile("gamma")
    p = prof["gamma"]
    low, high = p.interval
    assert low < f.estimate["gamma"] < high
    assert p.x_path.shape == (len(p.fval_path), 2)
    assert np.isclose(p.ratio_path.max(), 1.0)
    # The interval's ends are where the likelihood ratio falls to exp(−χ²₁,₀.₉₅ / 2).
    inside = (p.x_path[:, 0] >= low) & (p.x_path[:, 0] <= high)
    assert (p.ratio_path[inside] >= math.exp(-1.9208) - 1e-6).all()
    assert (p.ratio_path[~inside] <= math.exp(-1.9208) + 1e-6).all()
    # Close to the Wald interval for a well-determined parameter.
    assert abs((high - low) / (f.ci_high["gamma"] - f.ci_low["gamma"]) - 1) < 0.2


def test_value_errors(tmp_path):
    with pytest.raises(ValueError, match="unknown scenario 'nope'"):
        neolung.Model("nope")
    with pytest.raises(ValueError, match="unknown model 'taa2'"):
        neolung.Model("low-none", model="taa2")
    with pytest.raises(ValueError, match="gamma = -1: needs a value > 0"):
        neolung.Model("low-none", set={"gamma": -1.0})
    with pytest.raises(ValueError, match="unknown parameter|no parameter"):
        neolung.Model("low-none", set={"gama": 1.0})
    with pytest.raises(ValueError, match="initial P_el"):
        neolung.Model("low-none", initial_pel="lots")
    m = neolung.Model("low-none")
    with pytest.raises(ValueError, match="no parameter named 'q'"):
        m.parameter_values(["q"])
    with pytest.raises(ValueError, match="must not decrease"):
        m.simulate([0.0, 1.0, 0.5])
    with pytest.raises(ValueError, match="finite and ≥ 0"):
        m.simulate([-1.0, 1.0])
    with pytest.raises(ValueError, match="method 'exact'"):
        m.sensitivities(T, method="exact")
    with pytest.raises(ValueError, match="not one of the 20 analysed"):
        m.sensitivities(T, params="Pao")
    with pytest.raises(ValueError, match="beta = 0: sensitivities are computed relative"):
        neolung.Model("low-none", set={"beta": 0.0}).sensitivities(T, params="beta")
    with pytest.raises(ValueError, match="required column"):
        m.fit({"t": T, "ppl": T})
    with pytest.raises(ValueError, match="k is not fitted"):
        m.fit(synthetic("low-none", 0.02, 1), params="gamma", start={"k": 0.1})
    with pytest.raises(ValueError, match="does not increase"):
        m.fit({"t": [2.0, 2.0, 2.1], "flow": [1.0, 2, 3], "ppl": [1.0, 2, 3]})
    bad = tmp_path / "bad.csv"
    bad.write_text("t,flow,ppl\n2.0,ten,-1.5\n")
    with pytest.raises(ValueError, match="line 2, column 'flow'"):
        m.fit(bad)
    with pytest.raises(ValueError, match="no such|cannot read|No such"):
        m.fit(tmp_path / "missing.csv")
    with pytest.raises(ValueError, match="criterion"):
        neolung.design(tmp_path / "x.toml", criterion="z")
    with pytest.raises(ValueError, match="unknown method"):
        neolung.gsa("low-none", method="fast")


def test_solve_error_is_a_runtime_error():
    assert issubclass(neolung.SolveError, RuntimeError)
    # A muscle pressure far outside physiology drives the collapsible airway out of its domain.
    m = neolung.Model("low-none", set={"Amus": 400.0})
    with pytest.raises(neolung.SolveError):
        m.simulate(T)
    with pytest.raises(neolung.SolveError):
        m.sensitivities(T, params="k")


def test_quickstart_example_runs(tmp_path):
    import pathlib
    import subprocess
    import sys

    script = pathlib.Path(__file__).resolve().parents[1] / "examples" / "quickstart.py"
    out = subprocess.run([sys.executable, str(script), str(tmp_path / "q.png")], check=True,
                         capture_output=True, text=True)
    assert "gamma" in out.stdout
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return
    assert (tmp_path / "q.png").stat().st_size > 10_000


@pytest.mark.parametrize("page", ["README.md", "docs/python.md"])
def test_documented_example_runs(tmp_path, page):
    """The Python example of the README and of the guide's page, as written (run beside a link
    to examples/)."""
    import pathlib
    import re
    import subprocess
    import sys

    pytest.importorskip("matplotlib")
    repo = pathlib.Path(__file__).resolve().parents[2]
    text = (repo / page).read_text()
    code = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    (tmp_path / "examples").symlink_to(repo / "examples")
    subprocess.run([sys.executable, "-c", "import matplotlib; matplotlib.use('Agg')\n" + code],
                   check=True, cwd=tmp_path, capture_output=True)
    assert (tmp_path / "dVdot_dgamma.png").exists()


def test_probed_inputs_are_refused_or_taken():
    m = neolung.Model("low-none")
    with pytest.raises(ValueError, match="complex"):
        m.simulate(T + 0j)
    with pytest.raises(ValueError, match="not None"):
        m.simulate(None)
    with pytest.raises(ValueError, match="samples: a non-negative whole number"):
        neolung.gsa("high-none", method="sobol", samples=-4)
    with pytest.raises(ValueError, match="trajectories: a whole number"):
        neolung.gsa("high-none", method="morris", trajectories=2.5)
    # start and bounds as (name, value) pairs are the mapping's fit, to the bit.
    rec = m.simulate(T)
    data = {"t": rec.t[200:400], "flow": rec.y[200:400, 0], "ppl": rec.y[200:400, 1]}
    a = m.fit(data, params="k,gamma", start={"gamma": 1.05}, bounds={"k": (0.05, 0.1)})
    b = m.fit(data, params="k,gamma", start=[("gamma", 1.05)], bounds=[("k", (0.05, 0.1))])
    assert a.estimate == b.estimate and a.cost == b.cost
    with pytest.raises(ValueError, match="start: a mapping"):
        m.fit(data, params="k", start=[1.0])


def test_the_namespace_is_the_public_api():
    public = {n for n in dir(neolung) if not n.startswith("_")}
    assert public == set(neolung.__all__) - {"__version__"}
    assert neolung.Model.__module__ == "neolung"


@pytest.mark.parametrize("model,scenario", [("lung", "high-none"), ("taa", "baseline")])
def test_ctrl_c_stops_a_long_gsa_promptly(model, scenario):
    import _thread
    import threading
    import time

    # About a minute of Morris runs; interrupted after half a second.
    kw = dict(model=model, method="morris", trajectories=4000)
    timer = threading.Timer(0.5, _thread.interrupt_main)
    start = time.monotonic()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            neolung.gsa(scenario, **kw)
    finally:
        timer.cancel()
    assert time.monotonic() - start < 5.0
