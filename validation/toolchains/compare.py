"""neolung's exact sensitivities against SUNDIALS CVODES and against the paper's toolchain (ode15s
and forward differences, in GNU Octave) on the same computation, measured in one run: the 20
analysed parameters of each scenario, rtol = atol = 1e-8, the paper's grid to 4 s.

    python3 validation/toolchains/compare.py [ROUNDS] [REPETITIONS]

Needs a C compiler, SUNDIALS and Octave (Debian: `apt-get install libsundials-dev octave`), the
neolung binary (`cargo build --release`) and the neolung Python package in this interpreter
(`pip install ./python`). Builds `lung_cvodes.c`, then, alternating round by round, times
neolung's library call (`lung::identify::sensitivities`, from Rust, warm) and CVODES's solve with
forward sensitivities (difference-quotient sensitivity right-hand side; with its sensitivity
error control off, and once with it on); times `lung_ode15s.m` once a scenario; and compares
CVODES's scaled sensitivities Ŝ with neolung's exact ones (`neolung sensitivity --out`).
Prints a Markdown table.
"""

import csv
import json
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile

import numpy as np

import neolung

HERE = pathlib.Path(__file__).resolve().parent
REPO = HERE.parents[1]
SCENARIOS = ["high-none", "high-grunt", "high-cpap", "low-none", "low-grunt", "low-cpap"]


def build(tmp: pathlib.Path) -> pathlib.Path:
    exe = tmp / "lung_cvodes"
    subprocess.run(["cc", "-O2", "-o", str(exe), str(HERE / "lung_cvodes.c"),
                    "-lsundials_cvodes", "-lsundials_nvecserial", "-lm"], check=True)
    return exe


def cvodes(exe, scenario, reps, error_control, out=None):
    args = [str(exe), scenario, str(reps), "on" if error_control else "off"]
    args += [str(out)] if out else []
    return json.loads(subprocess.run(args, check=True, capture_output=True, text=True).stdout)


def octave(scenario):
    out = subprocess.run(["octave", "--no-gui", "--quiet", str(HERE / "lung_ode15s.m"), scenario,
                          "1"], check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])["median_ms"]


def matrix(path):
    with open(path) as fh:
        rows = list(csv.reader(fh))
    return np.array([[float(v) for v in r[2:]] for r in rows[1:]])


def column_errors(ours, theirs):
    """Each column's largest difference relative to the column's largest |value| (neolung's)."""
    scale = np.abs(ours).max(axis=0)
    return np.abs(theirs - ours).max(axis=0) / np.where(scale > 0, scale, 1.0)


def main(rounds: int, reps: int) -> None:
    binary = os.environ.get("NEOLUNG_CLI", str(REPO / "target" / "release" / "neolung"))
    with tempfile.TemporaryDirectory() as d:
        tmp = pathlib.Path(d)
        exe = build(tmp)
        times = {s: {"neolung": [], "off": []} for s in SCENARIOS}
        for _ in range(rounds):
            for s in SCENARIOS:
                times[s]["neolung"].append(statistics.median(
                    neolung._neolung._library_seconds(s, reps)) * 1e3)
                times[s]["off"].append(cvodes(exe, s, reps, False)["median_ms"])
        print(f"{rounds} rounds of {reps} repetitions each, medians of the rounds' medians (ms)\n")
        print("| scenario | neolung, exact | CVODES, sens. error control off | ratio | CVODES, on | "
              "ratio | Octave ode15s + the paper's FD | ratio | CVODES steps off / on | "
              "CVODES Ŝ column error off: median, largest | on |")
        print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
        for s in SCENARIOS:
            ours = statistics.median(times[s]["neolung"])
            off = statistics.median(times[s]["off"])
            on = cvodes(exe, s, 3, True, tmp / f"{s}-on.csv")
            last_off = cvodes(exe, s, 1, False, tmp / f"{s}-off.csv")
            subprocess.run([binary, "sensitivity", "--scenario", s, "--out", str(tmp / "ours"),
                            "--force"], check=True, capture_output=True)
            exact = matrix(tmp / "ours" / s / "sensitivity.csv")
            e_off = column_errors(exact, matrix(tmp / f"{s}-off.csv"))
            e_on = column_errors(exact, matrix(tmp / f"{s}-on.csv"))
            ode15s = octave(s)
            print(f"| {s} | {ours:.2f} | {off:.1f} | {off / ours:.0f}× | {on['median_ms']:.0f} | "
                  f"{on['median_ms'] / ours:.0f}× | {ode15s / 1e3:.1f} s | {ode15s / ours:.0f}× | "
                  f"{last_off['steps']} / {on['steps']} | "
                  f"{np.median(e_off):.1e}, {e_off.max():.1e} | {np.median(e_on):.1e}, "
                  f"{e_on.max():.1e} |")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 3, int(sys.argv[2]) if len(sys.argv) > 2 else 20)
