"""Independent implementations of the foster and taa models in Python (numpy/scipy), written
from their equations as the models issue and FIELD.md state them (units converted from the
authors' litres by hand), sharing no code or number with neolung, to check
`neolung … --model foster|taa` from outside.

For every scenario of both models it:

1. solves the model with scipy's Radau at rtol = atol = 1e-12 from P_el(0) at the static
   balance (brentq), and compares the states with `neolung simulate --model M --csv` at 1e-12;
2. compares the static balance (P_el, FRC) with `simulate --json`;
3. computes the last breath's V_T, V_E, peak inspiratory flow, P_pl swing, min V_A and (taa)
   the phase angle from a 1/1000-breath grid of the scipy solution, and compares them with
   `simulate --json` (neolung at its default 1e-8);
4. for two scenarios per model and a few parameters, compares neolung's exact Ŝ columns
   (`sensitivity --out`, 1e-11) with central differences of scipy's 1e-12 solves.

Usage (from the repository's root, after `cargo build --release`; needs numpy and scipy):

    python3 validation/independent/models_scipy.py [--check] [path/to/neolung]

With `--check` (as `.ci/run` calls it) it exits with status 1 if any state differs by more
than STATE_CHECK of its largest value, the balance by more than BALANCE_CHECK relative, a breath
quantity by more than QUANTITY_CHECK relative (the phase angle: PHASE_CHECK degrees), or a
sensitivity column by more than SENS_CHECK of its largest value.
"""

import csv
import json
import math
import os
import subprocess
import sys
import tempfile

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

STATE_CHECK = 1e-8
BALANCE_CHECK = 1e-10
QUANTITY_CHECK = 1e-5
PHASE_CHECK = 0.05
SENS_CHECK = 1e-4

# ---- foster: the seed lung with F_rec = 1/(1 + e^{-(P_el - c_F)/d_F}), no R_u,mult ----

FOSTER_NOMINAL = dict(
    cF=0.1, dF=0.4, k=0.07, TLC=63.0, RV=23.0, RR=60.0, nu=0.25, cw=0.0, dw=0.48, Amus=1.85,
    Rum=20.0, Ku=60.0, Kc=0.1, Rsm=12.0, Rsd=20.0, Ks=-15.0, Iu=0.33, cc=4.4, dc=4.4,
    Vcmax=2.5, Cve=0.005, Rve=20.0, Pao=0.0,
)
FOSTER_LUNGS = {
    "treated": dict(cF=0.1, dF=0.4, k=0.07, TLC=63.0),
    "deficient": dict(cF=8.0, dF=3.0, k=0.04, TLC=53.0),
}
FOSTER_SCENARIOS = {
    f"{lung}-cpap{p}": dict(FOSTER_LUNGS[lung], Pao=float(p))
    for lung in ("treated", "deficient") for p in (0, 2, 4, 6, 8)
}


def per_ml(p):
    """Resistances and inertance per litre -> per ml, K_u per L^2 -> per ml^2, C_ve L -> ml."""
    c = dict(p)
    for name in ("Kc", "Rsm", "Rsd", "Rve", "Rum", "Iu", "Rrc", "Rab"):
        if name in c:
            c[name] = p[name] / 1000.0
    c["Ku"] = p["Ku"] * 1e-6
    c["Cve"] = p["Cve"] * 1000.0
    c["VC"] = p["TLC"] - p["RV"]
    c["w"] = 2.0 * math.pi * p["RR"] / 60.0
    return c


def foster_constants(values):
    c = per_ml(values)
    c["bw"] = c["nu"] * c["VC"] / math.log(1.0 + math.exp(-c["cw"] / c["dw"]))
    return c


def foster_lung(pel, c):
    s = 1.0 / (1.0 + math.exp(-(pel - c["cF"]) / c["dF"]))
    e = math.exp(-c["k"] * pel)
    va = s * c["VC"] * (1.0 - e) + c["RV"]
    ca = s * c["VC"] * c["k"] * e + c["VC"] * (1.0 - e) * s * (1.0 - s) / c["dF"]
    return va, ca


def foster_pcw(vcw, c):
    return c["cw"] + c["dw"] * math.log(math.expm1((vcw - c["RV"]) / c["bw"]))


def foster_balance(c):
    return brentq(lambda p: p + foster_pcw(foster_lung(p, c)[0], c), 1e-9, 50.0, xtol=1e-15,
                  rtol=1e-15)


def foster_rhs(t, y, c):
    vdot, vc, pel, pve = y
    pmus = c["Amus"] * (math.cos(c["w"] * t) - 1.0)
    va, ca = foster_lung(pel, c)
    ppl = foster_pcw(va + vc, c) + pmus
    ptm = c["cc"] - c["dc"] * math.log(c["Vcmax"] / vc - 1.0)
    pc, pa = ptm + ppl, pel + pve + ppl
    rc = c["Kc"] * (c["Vcmax"] / vc) ** 2
    rs = c["Rsd"] * math.exp(c["Ks"] * (va - c["RV"]) / c["VC"]) + c["Rsm"]
    ru = c["Rum"] + c["Ku"] * abs(vdot)
    vdot_a = (pc - pa) / rs
    return [(c["Pao"] - (vdot * rc + pc) - ru * vdot) / c["Iu"], vdot - vdot_a, vdot_a / ca,
            (vdot_a - pve / c["Rve"]) / c["Cve"]]


def foster_observe(t, y, c):
    """V̇, P_pl, V_A at one state."""
    vdot, vc, pel, _ = y
    va, _ = foster_lung(pel, c)
    return vdot, foster_pcw(va + vc, c) + c["Amus"] * (math.cos(c["w"] * t) - 1.0), va


FOSTER = dict(
    name="foster", nominal=FOSTER_NOMINAL, scenarios=FOSTER_SCENARIOS, constants=foster_constants,
    balance=foster_balance, lung=foster_lung, rhs=foster_rhs, observe=foster_observe,
    y0=lambda c, pel: [0.0, 0.1, pel, 0.0], states=["Vdot", "Vc", "Pel", "Pve"],
    observables=["Vdot", "Ppl"], sens=[("deficient-cpap4", ["cF", "dF", "Amus"]),
                                       ("treated-cpap8", ["k", "Rum", "dw"])],
)

# ---- taa: rib cage and abdomen (the equations, ml) ----

TAA_NOMINAL = dict(
    TLC=63.0, RV=23.0, popn=0.1, pran=0.5, beta=0.01, gamma=1.0, k=0.05, vrc=4.25, vab=4.0,
    mrc=0.4, RR=60.0, Pfrac=0.52, Apic=1.0, Amus=4.4, Rsm=12.0, Rsd=20.0, Ks=-15.0, Rum=20.0,
    Ku=60.0, Iu=0.33, pcmax=4.4, pcran=4.4, Kc=0.1, Vcmax=2.5, Cve=0.005, Rve=20.0, Rrc=1.0,
    Rab=1.0, Pao=0.0,
)
INJURED = dict(popn=15.0, pran=3.0, beta=0.1)
COMBINED = dict(INJURED, mrc=0.08, Rsm=120.0, Apic=0.0, Pfrac=0.28)
TAA_SCENARIOS = {
    "baseline": {}, "high-cw": dict(mrc=0.08), "high-rum": dict(Rum=230.0),
    "high-rsm": dict(Rsm=120.0), "no-apic": dict(Apic=0.0), "low-pfrac": dict(Pfrac=0.28),
    "high-rr": dict(RR=100.0),
    "preterm": dict(mrc=0.08, Rum=230.0, Rsm=120.0, Apic=0.0, Pfrac=0.28, RR=100.0),
    "injured-low-cw": dict(INJURED), "injured-high-cw": dict(INJURED, mrc=0.08),
    "injured-combined": dict(COMBINED), "ett-cpap": dict(COMBINED, Rum=100.0, Pao=8.0),
    "nasal-cpap": dict(COMBINED, Pao=8.0), "nasal-cpap-stiff-cw": dict(COMBINED, Pao=8.0, mrc=0.4),
    "nasal-cpap-stiff-cw-ia": dict(COMBINED, Pao=8.0, mrc=0.4, Apic=1.0),
    "nasal-cpap-stiff-cw-ia-costals": dict(COMBINED, Pao=8.0, mrc=0.4, Apic=1.0, Pfrac=0.52),
}


def taa_constants(values):
    c = per_ml(values)
    e = math.exp(c["popn"] / c["pran"])
    c["alpha"] = ((1.0 + e) * c["beta"] - c["gamma"]) / e
    v = c["vrc"]
    c["src"] = 22.6974 * c["mrc"] / math.log((math.exp(8.0 / v) - 1.0) / (math.exp(0.1 / v) - 1.0))
    c["trc"] = -c["src"] * math.log(math.exp(8.0 / v) - 1.0)
    v = c["vab"]
    c["sab"] = 5.6 / math.log((math.exp(4.8 / v) - 1.0) / (math.exp(1.16 / v) - 1.0))
    c["tab"] = -c["sab"] * math.log(math.exp(1.16 / v) - 1.0)
    return c


def taa_lung(pel, c):
    a, g = c["alpha"], c["gamma"]
    s = 1.0 / (1.0 + math.exp(-(pel - c["popn"]) / c["pran"]))
    f, df = a + (g - a) * s, (g - a) * s * (1.0 - s) / c["pran"]
    e = math.exp(-c["k"] * pel)
    return f * c["VC"] * (1.0 - e) + c["RV"], c["VC"] * c["k"] * e * f + c["VC"] * (1.0 - e) * df


def taa_relaxed_chest_wall(p, c):
    return (c["RV"] + c["vrc"] * math.log1p(math.exp((p - c["trc"]) / c["src"]))
            + c["vab"] * math.log1p(math.exp((p - c["tab"]) / c["sab"])))


def taa_balance(c):
    return brentq(lambda p: taa_lung(p, c)[0] - taa_relaxed_chest_wall(-p, c), 0.0, 60.0,
                  xtol=1e-15, rtol=1e-15)


def taa_parts(t, y, c):
    vdot, pel, vc, pve, vrc = y
    cos = math.cos(c["w"] * t) - 1.0
    pmus, pic = c["Amus"] * cos, c["Apic"] * cos
    pco = c["Pfrac"] * pmus
    pcr = pmus - pco
    va, ca = taa_lung(pel, c)
    vab = va + vc - vrc - c["RV"]
    prc = c["trc"] + c["src"] * math.log(math.expm1(vrc / c["vrc"]))
    pab = c["tab"] + c["sab"] * math.log(math.expm1(vab / c["vab"]))
    vdot_rc = ((pcr + vdot * c["Rab"] + pab - pic - prc) / c["Rrc"]) / (1.0 + c["Rab"] / c["Rrc"])
    ppl = vdot_rc * c["Rrc"] + prc + pco + pic
    return vdot_rc, ppl, va, ca, vab


def taa_rhs(t, y, c):
    vdot, pel, vc, pve, vrc = y
    vdot_rc, ppl, va, ca, _ = taa_parts(t, y, c)
    pa = pel + pve + ppl
    pc = c["pcmax"] - c["pcran"] * math.log(c["Vcmax"] / vc - 1.0) + ppl
    pu = vdot * c["Kc"] * (c["Vcmax"] / vc) ** 2 + pc
    ru = c["Rum"] + c["Ku"] * abs(vdot)
    rs = c["Rsd"] * math.exp(c["Ks"] * (va - c["RV"]) / c["VC"]) + c["Rsm"]
    vdot_a = (pc - pa) / rs
    return [(c["Pao"] - pu - ru * vdot) / c["Iu"], vdot_a / ca, vdot - vdot_a,
            (vdot_a - pve / c["Rve"]) / c["Cve"], vdot_rc]


def taa_observe(t, y, c):
    """V̇, P_pl, V_rc, V_ab, V_A at one state."""
    _, ppl, va, _, vab = taa_parts(t, y, c)
    return y[0], ppl, y[4], vab, va


TAA = dict(
    name="taa", nominal=TAA_NOMINAL, scenarios=TAA_SCENARIOS, constants=taa_constants,
    balance=taa_balance, lung=taa_lung, rhs=taa_rhs, observe=taa_observe,
    y0=lambda c, pel: [0.0, pel, 0.1, 0.0, 0.1], states=["Vdot", "Pel", "Vc", "Pve", "Vrc"],
    observables=["Vdot", "Ppl", "Vrc", "Vab"], sens=[("baseline", ["mrc", "Pfrac", "vab"]),
                                                     ("preterm", ["Pfrac", "Rrc", "k"])],
)

# ---- solving and comparing ----


def values_of(model, scenario, factors=None):
    v = dict(model["nominal"], **model["scenarios"][scenario])
    for name, f in (factors or {}).items():
        v[name] *= f
    return v


def solve(model, values, t_eval, tol=1e-12):
    c = model["constants"](values)
    pel = model["balance"](c)
    y0 = model["y0"](c, pel)
    sol = solve_ivp(model["rhs"], (0.0, t_eval[-1]), y0, method="Radau", t_eval=t_eval,
                    rtol=tol, atol=tol, args=(c,))
    if not sol.success:
        raise RuntimeError(f"{model['name']}: scipy's Radau failed: {sol.message}")
    return c, pel, sol


def last_peak(t, y):
    """The last strict local maximum, refined by the parabola through its neighbours."""
    for i in range(len(y) - 2, 0, -1):
        if y[i] > y[i - 1] and y[i] >= y[i + 1]:
            l, m, r = y[i - 1], y[i], y[i + 1]
            h = t[i] - t[i - 1]
            curv = l - 2.0 * m + r
            return t[i] + (0.5 * h * (l - r) / curv if curv < 0.0 else 0.0)
    return None


def breath_quantities(model, values, c, sol, breaths=5):
    """The last of `breaths` breaths from a solution holding its 1/1000-breath grid
    (`last_breath_grid`): V_T, V_E, PIF, P_pl swing, min V_A (and the phase angle)."""
    period = 60.0 / values["RR"]
    keep = np.searchsorted(sol.t, last_breath_grid(values, breaths))
    t = sol.t[keep]
    obs = np.array([model["observe"](ti, yi, c) for ti, yi in zip(t, sol.y.T[keep])]).T
    va, vdot, ppl = obs[-1], obs[0], obs[1]
    vt = va.max() - va.min()
    out = dict(VT=vt, VE=vt * values["RR"], PIF=vdot.max(), Ppl_swing=ppl.max() - ppl.min(),
               EELV=va.min())
    if model["name"] == "taa":
        tab, trc = last_peak(t, obs[3]), last_peak(t, obs[2])
        out["phase"] = abs(tab - trc) * 360.0 / period
    return out


def last_breath_grid(values, breaths=5):
    period = 60.0 / values["RR"]
    a = (breaths - 1) * period
    return np.array([a + k * period / 1000.0 for k in range(1, 1001)])


def run(binary, *args):
    out = subprocess.run([binary, *args], capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(f"neolung {' '.join(args)}: {out.stderr}")
    return out.stdout


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return rows


def check_model(model, binary, tmp, failures):
    name = model["name"]
    print(f"\n== {name} ==")
    path = os.path.join(tmp, f"{name}.csv")
    run(binary, "simulate", "--model", name, "--scenario", "all", "--rtol", "1e-12", "--atol",
        "1e-12", "--csv", path)
    rows = read_csv(path)
    sims = json.loads(run(binary, "simulate", "--model", name, "--scenario", "all", "--json"))
    by_name = {s["scenario"]: s for s in sims}
    print(f"{'scenario':<32} {'state err (of max)':>19} {'P_el(0) rel':>12} "
          f"{'worst quantity':>22}" + ("  phase, and its difference" if name == "taa" else ""))
    for scenario in model["scenarios"]:
        values = values_of(model, scenario)
        mine = [r for r in rows if r["scenario"] == scenario]
        t = np.array([float(r["t"]) for r in mine])
        ours = np.array([[float(r[s]) for s in model["states"]] for r in mine]).T
        grid = last_breath_grid(values)
        both = np.unique(np.concatenate((t, grid)))
        c, pel, sol = solve(model, values, both)
        at = np.searchsorted(sol.t, t)
        err = max(np.abs(ours[k] - sol.y[k][at]).max() / max(np.abs(sol.y[k]).max(), 1e-300)
                  for k in range(len(model["states"])))
        s = by_name[scenario]
        bal = abs(s["pel_at_frc"] - pel) / pel
        frc = abs(s["frc_ml"] - model["lung"](pel, c)[0]) / s["frc_ml"]
        q = breath_quantities(model, values, c, sol)
        worst, worst_name, phase = 0.0, "", ""
        for key, v in q.items():
            theirs = s["breaths"][4][key]
            d = abs(theirs - v) if key == "phase" else abs(theirs - v) / max(abs(v), 1e-300)
            limit = PHASE_CHECK if key == "phase" else QUANTITY_CHECK
            if key == "phase":
                phase = f"{v:8.3f}° {d:8.1e}°"
            if d / limit > worst:
                worst, worst_name = d / limit, f"{key} {d:.1e}"
            if d > limit:
                failures.append(f"{name} {scenario}: breath 5 {key} {theirs} vs scipy {v}")
        print(f"{scenario:<32} {err:>19.2e} {bal:>12.2e} {worst_name:>22} {phase}")
        if err > STATE_CHECK:
            failures.append(f"{name} {scenario}: states differ by {err:.2e} of their maxima")
        if bal > BALANCE_CHECK or frc > BALANCE_CHECK:
            failures.append(f"{name} {scenario}: balance {bal:.2e}, FRC {frc:.2e} relative")
    for scenario, params in model["sens"]:
        out = os.path.join(tmp, f"{name}-{scenario}-s")
        run(binary, "sensitivity", "--model", name, "--scenario", scenario, "--params",
            ",".join(params), "--rtol", "1e-11", "--atol", "1e-11", "--out", out)
        s_rows = read_csv(os.path.join(out, scenario, "sensitivity.csv"))
        times = sorted({float(r["t"]) for r in s_rows})
        t_eval = np.array([0.0] + times)
        obs = lambda c, sol: np.array([model["observe"](ti, yi, c)
                                       for ti, yi in zip(sol.t[1:], sol.y.T[1:])]).T
        cm, _, mid = solve(model, values_of(model, scenario), t_eval)
        om = obs(cm, mid)
        for p in params:
            h = 1e-4
            (cu, _, up), (cd, _, down) = (
                solve(model, values_of(model, scenario, {p: 1.0 + h}), t_eval),
                solve(model, values_of(model, scenario, {p: 1.0 - h}), t_eval))
            ou, od = obs(cu, up), obs(cd, down)
            worst = 0.0
            for k, o in enumerate(model["observables"]):
                fd = (ou[k] - od[k]) / (2.0 * h) / np.abs(om[k]).max()
                ad = np.array([float(r[p]) for r in s_rows if r["output"] == o])
                e = np.abs(ad - fd).max() / max(np.abs(fd).max(), 1e-300)
                worst = max(worst, e)
            print(f"  Ŝ {scenario} {p}: largest column error {worst:.2e} of its max")
            if worst > SENS_CHECK:
                failures.append(f"{name} {scenario}: Ŝ column {p} off by {worst:.2e}")


def main(argv):
    check = "--check" in argv
    rest = [a for a in argv if a != "--check"]
    binary = rest[0] if rest else "target/release/neolung"
    failures = []
    with tempfile.TemporaryDirectory() as tmp:
        for model in (FOSTER, TAA):
            check_model(model, binary, tmp, failures)
    if failures:
        print("\nFAILED:\n  " + "\n  ".join(failures))
        return 1 if check else 0
    print("\nall checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
