"""An independent implementation of the lung model in Python (numpy/scipy), written from
MODEL.md and the paper's Table SSparams alone, to check neolung from outside.

For the six scenarios (0-5 s, outputs every 10 ms) it:

1. Solves the model with scipy's Radau (Radau IIA, order 5, the method neolung implements) at
   rtol = atol = 1e-12 and compares the four states with `neolung simulate --csv` at 1e-8 and
   at 1e-12.
2. Solves it again with scipy's Radau at neolung's tolerance (1e-8) and prints scipy's counts
   (right-hand sides, Jacobians, LU factorizations) next to neolung's (`simulate --json`): how
   many evaluations a Radau IIA solver needs for this model at this tolerance.
3. Compares neolung's exact scaled sensitivities Ŝ (`neolung sensitivity --out`) with central
   differences of scipy's 1e-12 solves, for a few parameters of two scenarios.
4. Redoes the ranking and SVD/QR subset selection of neolung's Ŝ (all 20 parameters) with
   numpy/LAPACK and compares them with neolung's (`sensitivity --json`).
5. Computes FRC (the static balance, by Brent's method) and each breath's V_T, C_L and C_w, and
   compares them with `neolung simulate --json`.

Usage (from the repository's root, after `cargo build --release`; needs numpy and scipy):

    python3 validation/independent/lung_scipy.py [--check] [path/to/neolung]

With `--check` (as `.ci/run` calls it) it exits with status 1 if any state differs from scipy's
1e-12 solution by more than CHECK[tol] of that state's largest value, or any sensitivity column
from its central differences by more than SENS_CHECK of the column's largest value, or if
LAPACK's selection differs from neolung's (LINALG_CHECK), or FRC (FRC_CHECK) or a breath
summary (SUMMARY_CHECK).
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
from scipy.linalg import qr, svd

# Table SSparams, the paper's units (ml; cmH2O; s; resistances in cmH2O·s/L, I_u in
# cmH2O·s²/L, C_ve in L/cmH2O, K_u in cmH2O·s²/L²).
NOMINAL = dict(
    TLC=63.0, RV=23.0, RR=60.0, nu=0.25, cw=0.0, beta=0.01, gamma=1.0, k=0.07, cF=0.1,
    dF=0.4, cc=4.4, dc=4.4, Kc=0.1, Vcmax=2.5, Rsm=12.0, Rsd=20.0, Ks=-15.0, Iu=0.33,
    Cve=0.005, Rve=20.0, Rum=20.0, Ku=60.0,
)
# Table vary: A_mus, d_w, R_u,mult, P_ao and the published initial P_el.
SCENARIOS = {
    "high-none": (1.85, 0.48, 1.0, 0.0, 0.954),
    "high-grunt": (3.20, 0.48, 10.0, 0.0, 0.954),
    "high-cpap": (2.21, 0.48, 1.0, 5.0, 0.954),
    "low-none": (2.78, 2.4, 1.0, 0.0, 2.015),
    "low-grunt": (3.80, 2.4, 10.0, 0.0, 2.015),
    "low-cpap": (2.76, 2.4, 1.0, 5.0, 2.015),
}


def constants(scenario, factors=None):
    """Model constants in ml, s, cmH2O (MODEL.md, *Units*), with the parameters named in
    `factors` (the paper's names) multiplied by their factor before anything is derived."""
    amus, dw, rumult, pao, pel0 = SCENARIOS[scenario]
    p = dict(NOMINAL, Amus=amus, dw=dw, Rumult=rumult, Pao=pao)
    for name, factor in (factors or {}).items():
        p[name] *= factor
    c = dict(p)
    for name in ("Kc", "Rsm", "Rsd", "Rve", "Rum", "Iu"):
        c[name] = p[name] / 1000.0
    c["Cve"] = p["Cve"] * 1000.0
    c["Ku"] = p["Ku"] * 1e-6
    c["VC"] = p["TLC"] - p["RV"]
    c["f"] = p["RR"] / 60.0
    e = math.exp(p["cF"] / p["dF"])
    c["alpha"] = ((1.0 + e) * p["beta"] - p["gamma"]) / e
    c["bw"] = p["nu"] * c["VC"] / math.log(1.0 + math.exp(-p["cw"] / dw))
    return c, np.array([0.0, 0.1, pel0, 0.0])


def muscle_pressure(t, c):
    return c["Amus"] * math.cos(2.0 * math.pi * c["f"] * t) - c["Amus"]


def chest_wall_pressure(vcw, c):
    return c["cw"] + c["dw"] * math.log(math.expm1((vcw - c["RV"]) / c["bw"]))


def lung_volume(pel, c):
    """V_A and C_A = dV_A/dP_el."""
    alpha, gamma = c["alpha"], c["gamma"]
    sig = 1.0 / (1.0 + math.exp(-(pel - c["cF"]) / c["dF"]))
    frec = alpha + (gamma - alpha) * sig
    dfrec = (gamma - alpha) * sig * (1.0 - sig) / c["dF"]
    ekp = math.exp(-c["k"] * pel)
    va = c["VC"] * (1.0 - ekp) * frec + c["RV"]
    ca = c["VC"] * c["k"] * ekp * frec + c["VC"] * (1.0 - ekp) * dfrec
    return va, ca


def pleural_pressure(t, y, c):
    """P_pl = P_cw(V_A + V_c) + P_mus."""
    va, _ = lung_volume(y[2], c)
    return chest_wall_pressure(va + y[1], c) + muscle_pressure(t, c)


def rhs(t, y, c):
    """MODEL.md, *Right-hand side*, steps 1-9."""
    vdot, vc, pel, pve = y
    if not (0.0 < vc < c["Vcmax"]):
        raise ValueError(f"V_c = {vc} left (0, V_c,max)")
    pmus = muscle_pressure(t, c)
    va, ca = lung_volume(pel, c)
    pcw = chest_wall_pressure(va + vc, c)
    ptm = c["cc"] - c["dc"] * math.log(c["Vcmax"] / vc - 1.0)
    ppl = pcw + pmus
    pa = pel + pve + ppl
    pc = ptm + ppl
    rc = c["Kc"] * (c["Vcmax"] / vc) ** 2
    rs = c["Rsd"] * math.exp(c["Ks"] * (va - c["RV"]) / c["VC"]) + c["Rsm"]
    ru = c["Rum"] + c["Ku"] * abs(vdot)
    if vdot < 0.0:
        ru *= c["Rumult"]
    vdot_a = (pc - pa) / rs
    pu = pc + rc * vdot
    return [
        (c["Pao"] - pu - ru * vdot) / c["Iu"],
        vdot - vdot_a,
        vdot_a / ca,
        (vdot_a - pve / c["Rve"]) / c["Cve"],
    ]


def solve(scenario, tol, t_eval, factors=None):
    c, y0 = constants(scenario, factors)
    sol = solve_ivp(rhs, (0.0, t_eval[-1]), y0, method="Radau", t_eval=t_eval, rtol=tol,
                    atol=tol, args=(c,))
    if not sol.success:
        raise RuntimeError(f"{scenario}: scipy's Radau failed: {sol.message}")
    return sol


def outputs(scenario, factors=None):
    """V̇ and P_pl on the analysis window t = 2.00 ... 3.99 s, solved at 1e-12."""
    t = np.round(np.arange(0, 400) * 0.01, 2)
    sol = solve(scenario, 1e-12, t, factors)
    c, _ = constants(scenario, factors)
    window = t >= 2.0
    vdot = sol.y[0][window]
    ppl = np.array([pleural_pressure(ti, yi, c) for ti, yi in zip(t, sol.y.T)])[window]
    return vdot, ppl


def scaled_sensitivities(scenario, params, step=1e-4):
    """Ŝ = μ ∂y/∂μ / max|y| (ALGORITHMS.md: the nominal solution's scales), by central
    differences of 1e-12 solves at μ(1 ± step)."""
    nominal = outputs(scenario)
    scales = [np.max(np.abs(y)) for y in nominal]
    columns = {}
    for name in params:
        up = outputs(scenario, {name: 1.0 + step})
        down = outputs(scenario, {name: 1.0 - step})
        columns[name] = [(u - d) / (2.0 * step) / sc for u, d, sc in zip(up, down, scales)]
    return columns


def neolung_sensitivities(binary, scenario, params, tol):
    with tempfile.TemporaryDirectory() as d:
        subprocess.run([binary, "sensitivity", "--scenario", scenario, "--params",
                        ",".join(params), "--out", d, "--rtol", str(tol), "--atol", str(tol)],
                       check=True, capture_output=True)
        with open(os.path.join(d, scenario, "sensitivity.csv"), newline="") as f:
            rows = list(csv.DictReader(f))
    return {name: [np.array([float(r[name]) for r in rows if r["output"] == out])
                   for out in ("Vdot", "Ppl")] for name in params}


def neolung_states(binary, scenario, tol):
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "states.csv")
        subprocess.run([binary, "simulate", "--scenario", scenario, "--csv", path, "--rtol",
                        str(tol), "--atol", str(tol)], check=True, capture_output=True)
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    t = np.array([float(r["t"]) for r in rows])
    y = np.array([[float(r[k]) for k in ("Vdot", "Vc", "Pel", "Pve")] for r in rows])
    return t, y


def neolung_simulation(binary, scenario):
    """`neolung simulate --json` of one scenario: FRC, the breath summaries, solver counts."""
    out = subprocess.run([binary, "simulate", "--scenario", scenario, "--json"], check=True,
                         capture_output=True, text=True).stdout
    d = json.loads(out)
    return d[0] if isinstance(d, list) else d


# The largest difference allowed by `--check`, relative to each state's largest value: the
# 1e-12 solves agree to within 2e-10, the 1e-8 solve to within 4e-8 (its own error).
CHECK = {1e-8: 1e-6, 1e-12: 1e-9}
# Sensitivity columns compared, and the largest difference `--check` allows, relative to the
# column's largest |Ŝ|, for neolung's exact Ŝ at each tolerance: the two agree to within 1e-7
# at 1e-12 (the central differences' own error, largest across the grunting kinks) and 6e-7 at
# neolung's default 1e-8 (that solve's error).
SENS_CASES = {"high-none": ("gamma", "k", "Rum", "Amus"), "low-grunt": ("Rumult", "dw", "Rum")}
SENS_CHECK = {1e-8: 3e-6, 1e-12: 3e-7}
# Composite sensitivities and singular values must agree with numpy/LAPACK's to this relative
# difference (both are computed from the same Ŝ; only rounding differs).
LINALG_CHECK = 1e-10
# FRC (a static balance, no solve) and the breath summaries (V_T, C_L, C_w of each breath:
# neolung's default 1e-8 solve against scipy's 1e-12 one) must agree to these relative
# differences.
FRC_CHECK = 1e-10
SUMMARY_CHECK = 1e-6


def frc(scenario):
    """FRC: V_A at the static balance P_el + P_cw(V_A(P_el)) = 0 (V_c not included)."""
    c, _ = constants(scenario)

    def balance(pel):
        return pel + chest_wall_pressure(lung_volume(pel, c)[0], c)

    # P_cw needs V_A > RV; V_A(P_el) rises from RV at P_el = 0.
    pel = brentq(balance, 1e-6, 20.0, xtol=1e-15, rtol=1e-15)
    return lung_volume(pel, c)[0]


def breaths(scenario, t, y):
    """Per breath of the solution `y` at times `t` (the 10 ms grid, both ends of a breath
    included, as `simulate` does): V_T = ΔV_A, C_L = ΔV_A/ΔP_el at the V_A extremes,
    C_w = ΔV_cw/ΔP_cw at the V_cw extremes."""
    c, _ = constants(scenario)
    va = np.array([lung_volume(yi[2], c)[0] for yi in y])
    vcw = va + y[:, 1]
    pcw = np.array([chest_wall_pressure(v, c) for v in vcw])
    out = []
    for b in range(1, 6):
        idx = np.where((t >= b - 1 - 1e-9) & (t <= b + 1e-9))[0]
        amin, amax = idx[np.argmin(va[idx])], idx[np.argmax(va[idx])]
        wmin, wmax = idx[np.argmin(vcw[idx])], idx[np.argmax(vcw[idx])]
        out.append((va[amax] - va[amin], (va[amax] - va[amin]) / (y[amax, 2] - y[amin, 2]),
                    (vcw[wmax] - vcw[wmin]) / (pcw[wmax] - pcw[wmin])))
    return out


def lapack_selection(sens):
    """ALGORITHMS.md's ranking and subset selection, with LAPACK: composite S_j = ‖Ŝ_:,j‖₂,
    the singular values (sorted), ρ = #{σ_i/σ_1 > 1e-3} and the first ρ pivots of xGEQP3's
    column-pivoted QR of V[:, :ρ]ᵀ."""
    composite = np.linalg.norm(sens, axis=0)
    _, sigma, vt = svd(sens, full_matrices=False)
    order = np.argsort(-sigma, kind="stable")
    sigma, vt = sigma[order], vt[order]
    rho = int(np.sum(sigma / sigma[0] > 1e-3))
    _, _, pivots = qr(vt[:rho], pivoting=True, mode="economic")
    return composite, sigma, rho, list(pivots[:rho])


def neolung_selection(binary):
    """neolung's Ŝ of all six scenarios and what it selected from it."""
    with tempfile.TemporaryDirectory() as d:
        out = subprocess.run([binary, "sensitivity", "--scenario", "all", "--params", "all",
                              "--out", d, "--json"], check=True, capture_output=True,
                             text=True).stdout
        results = json.loads(out)
        for r in results:
            with open(os.path.join(d, r["scenario"], "sensitivity.csv"), newline="") as f:
                rows = list(csv.DictReader(f))
            r["matrix"] = np.array([[float(row[p]) for p in r["params"]] for row in rows])
    return results


def compare_states(binary):
    """Section 1: neolung's states at 1e-8 and 1e-12 against scipy's at 1e-12. Returns the
    failures and scipy's reference solutions, (t, y) per scenario."""
    failures, refs = [], {}
    names = ("Vdot", "Vc", "Pel", "Pve")
    for tol in (1e-8, 1e-12):
        print(f"Largest |neolung ({tol:g}) - scipy Radau (1e-12)| over t = 0, 0.01, ..., 5 s, and")
        print("the largest |state| for scale:")
        print(f"{'scenario':<11}" + "".join(f"{n:>22}" for n in names))
        for s in SCENARIOS:
            t, y = neolung_states(binary, s, tol)
            if s not in refs:
                refs[s] = (t, solve(s, 1e-12, t).y.T)
            ref = refs[s][1]
            diff = np.max(np.abs(y - ref), axis=0)
            scale = np.max(np.abs(ref), axis=0)
            failures += [f"{s} {names[i]} at {tol:g}: {diff[i]:.2e} of {scale[i]:.3g}"
                         for i in range(4) if diff[i] > CHECK[tol] * scale[i]]
            cells = [f"{diff[i]:9.2e} of {scale[i]:8.3g}" for i in range(4)]
            print(f"{s:<11}" + "".join(f"{x:>22}" for x in cells))
        print()
    return failures, refs


def compare_counts(simulations):
    """Section 2: scipy's work at 1e-8 beside neolung's (informative; checks nothing)."""
    print("Work at rtol = atol = 1e-8: scipy's Radau (dense output at the 501 times, free steps)")
    print("against neolung's (which lands a step on every output time):")
    print(f"{'scenario':<11}{'scipy rhs':>10}{'jac':>6}{'LU':>6}   {'neolung rhs':>11}{'jac':>6}"
          f"{'LU':>6}{'steps':>7}")
    for s in SCENARIOS:
        sol = solve(s, 1e-8, np.linspace(0.0, 5.0, 501))
        n = simulations[s]["solver"]
        print(f"{s:<11}{sol.nfev:>10}{sol.njev:>6}{sol.nlu:>6}   {n['rhs_evals']:>11}"
              f"{n['jacobian_evals']:>6}{n['factorizations']:>6}{n['steps']:>7}")
    print()


def compare_sensitivities(binary):
    """Section 3: neolung's exact Ŝ against central differences of scipy's solves."""
    failures = []
    print("Largest |Ŝ from neolung (exact) at 1e-8 and at 1e-12 - Ŝ from central differences")
    print("of scipy's 1e-12 solves (μ(1 ± 1e-4))| over the window's 200 times, relative to the")
    print("column's largest |Ŝ|, for V̇ and P_pl:")
    print(f"{'':<19}{'1e-8: Vdot':>12}{'Ppl':>9}{'1e-12: Vdot':>14}{'Ppl':>9}{'max |Ŝ|':>18}")
    for s, params in SENS_CASES.items():
        theirs = scaled_sensitivities(s, params)
        ours = {tol: neolung_sensitivities(binary, s, params, tol) for tol in SENS_CHECK}
        for name in params:
            cells = []
            for tol, limit in SENS_CHECK.items():
                for out, a, b in zip(("Vdot", "Ppl"), ours[tol][name], theirs[name]):
                    rel = np.max(np.abs(a - b)) / np.max(np.abs(b))
                    cells.append(f"{rel:9.1e}")
                    if rel > limit:
                        failures.append(f"{s} d{out}/d{name} at {tol:g}: {rel:.1e} of the "
                                        "column's largest")
            scale = "  ".join(f"{np.max(np.abs(b)):7.3g}" for b in theirs[name])
            print(f"{s:<11}{name:<8}{cells[0]:>12}{cells[1]:>9}{cells[2]:>14}{cells[3]:>9}"
                  f"{scale:>18}")
    print()
    return failures


def compare_selection(binary):
    """Section 4: LAPACK's ranking and subset selection of neolung's Ŝ against neolung's."""
    failures = []
    print("Ranking and subset selection of neolung's Ŝ (20 parameters) by numpy/LAPACK (SVD,")
    print("xGEQP3) against neolung's own (`sensitivity --json`): largest relative difference of")
    print("the composite sensitivities and singular values; numerical rank and subset equal?")
    for r in neolung_selection(binary):
        params = r["params"]
        composite, sigma, rho, pivots = lapack_selection(r["matrix"])
        ours_c = np.array([r["composite"][p] for p in params])
        dc = np.max(np.abs(ours_c - composite) / composite)
        ds = np.max(np.abs(np.array(r["singular_values"]) - sigma) / sigma[0])
        subset = [params[i] for i in pivots]
        same = rho == r["numerical_rank"] and subset == r["subset"]
        print(f"{r['scenario']:<11} composite {dc:8.1e}  σ {ds:8.1e}  ρ = {rho:2}  "
              f"subset {'equal' if same else 'DIFFERENT'}: {' '.join(subset)}")
        if max(dc, ds) > LINALG_CHECK or not same:
            failures.append(f"{r['scenario']}: selection differs (composite {dc:.1e}, σ {ds:.1e}, "
                            f"ρ {rho} against {r['numerical_rank']}, subset {subset} against "
                            f"{r['subset']})")
    print()
    return failures


def compare_summaries(simulations, refs):
    """Section 5: FRC and the breath summaries, from scipy's reference solutions."""
    failures = []
    print("FRC and the breath summaries, neolung (default 1e-8) against scipy (1e-12): FRC's")
    print("relative difference, breath 4's V_T, C_L, C_w (scipy's), and the largest relative")
    print("difference of V_T, C_L and C_w over the five breaths:")
    for s in SCENARIOS:
        d = simulations[s]
        ours = [(b["tidal_volume_ml"], b["lung_compliance"], b["chest_wall_compliance"])
                for b in d["breaths"]]
        frc_theirs, theirs = frc(s), breaths(s, *refs[s])
        dfrc = abs(d["frc_ml"] - frc_theirs) / frc_theirs
        dsum = max(abs(a - b) / abs(b) for o, t in zip(ours, theirs) for a, b in zip(o, t))
        vt, cl, cw = theirs[3]
        print(f"{s:<11} FRC {frc_theirs:7.3f} ml ({dfrc:7.1e})  breath 4: V_T {vt:5.2f} ml, "
              f"C_L {cl:4.2f}, C_w {cw:5.2f}  ({dsum:7.1e})")
        if dfrc > FRC_CHECK or dsum > SUMMARY_CHECK or len(ours) != len(theirs):
            failures.append(f"{s}: FRC or breath summaries differ (FRC {dfrc:.1e}, breaths "
                            f"{dsum:.1e}, {len(ours)} breaths against {len(theirs)})")
    return failures


def main():
    args = [a for a in sys.argv[1:] if a != "--check"]
    check = "--check" in sys.argv[1:]
    binary = args[0] if args else "target/release/neolung"
    simulations = {s: neolung_simulation(binary, s) for s in SCENARIOS}
    failures, refs = compare_states(binary)
    compare_counts(simulations)
    failures += compare_sensitivities(binary)
    failures += compare_selection(binary)
    failures += compare_summaries(simulations, refs)
    if check and failures:
        print("\nneolung and the independent implementation disagree:", file=sys.stderr)
        for f in failures:
            print(f"  {f}", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
