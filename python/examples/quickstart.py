"""neolung from Python in ten lines: simulate, exact sensitivities, a fit with its standard
errors, and a figure (drawn where matplotlib is installed).

    python python/examples/quickstart.py [FIGURE.png]
"""

import sys

import numpy as np

import neolung

m = neolung.Model("low-cpap")                       # a scenario of the paper, nominal values
t = np.arange(0, 401) * 0.01                        # 0 … 4 s at 100 Hz
sim = m.simulate(t)                                 # sim.x (401, 4), sim.y (401, 2): V̇, P_pl
s = m.sensitivities(t)                              # exact: s.sy (401, 20, 2) = ∂y/∂μ
print("Ŝ", s.scaled().shape, "in", f"{s.wall_seconds * 1e3:.1f} ms")

truth = neolung.Model("low-cpap", set={"gamma": 0.9}).simulate(t[200:])
rng = np.random.default_rng(1)
noisy = truth.y + 0.02 * np.abs(truth.y).max(axis=0) * rng.standard_normal(truth.y.shape)
f = m.fit({"t": truth.t, "flow": noisy[:, 0], "ppl": noisy[:, 1]}, params="gamma,k,Amus")
for name in f.names:
    print(f"{name:6} {f.estimate[name]:.4f} ± {f.std_error[name]:.4f}")

try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError:
    print("matplotlib is not installed: no figure")
    sys.exit(0)

fig, (a, b) = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
a.plot(truth.t, noisy[:, 0], ".", ms=2, label="data (γ = 0.9)")
a.plot(t, sim.y[:, 0], label="nominal model (γ = 1)")
a.set_ylabel("V̇ (ml/s)")
a.legend()
for j, name in enumerate(s.parameter_names[:4]):
    b.plot(t, s.sy[:, j, 0] * s.parameter_values[j], label=f"μ ∂V̇/∂μ, {name}")
b.set_xlabel("t (s)")
b.set_ylabel("relative sensitivity")
b.legend(fontsize=7)
out = sys.argv[1] if len(sys.argv) > 1 else "quickstart.png"
fig.savefig(out, dpi=120)
print("figure:", out)
