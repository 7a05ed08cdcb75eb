"""Writes the EDF/EDF+ files that neolung's EDF reader is tested on (tests/data/edf/), with two
independent writers from PyPI: pyedflib (EDFlib, in C) and edfio (pure Python). neolung's
tests read them and compare every sample with the functions below, to the file's digital
resolution, and fit the lung recording from the EDF file and from its CSV.

Usage (from the repository's root; needs numpy, pyedflib and edfio):

    python3 validation/independent/edf_fixtures.py

The files are committed, so the tests need no Python; rerun this to regenerate them.

1. pyedflib_mixed_rates.edf (EDF+C, records of 1 s, 10 s): `Flow` in L/s at 200 Hz,
   0.03 sin(2 pi t / 0.8); `Pes` in hPa at 50 Hz, -2 + 1.5 cos(2 pi t / 0.8); `Vol` in mL at
   200 Hz, 5 (1 - cos(2 pi t / 0.8)); annotations `Movement artefact` (4.0 s, 1.5 s),
   `Central apnea` (7.0 s, 2.0 s) and `sigh` (2.5 s, no duration).
2. edfio_plain.edf (written by edfio, records of 0.5 s, 6 s): `flow` in ml/s at 100 Hz,
   20 sin(2 pi t / 0.6), and `ppl` in cmH2O at 100 Hz, -3 + cos(2 pi t / 0.6), named as
   neolung's signals so that no --channels is needed.
3. lung_variable.edf (EDF+C by pyedflib, records of 1 s, 100 Hz): the columns of
   lung_variable.csv (a neolung recording of variable breathing with 2 % noise, 20 s) as
   `Flow` (L/s), `Paw-Pes` (cmH2O) and `Volume` (mL), annotated `Movement artefact` at
   12.0 s for 1.0 s.
"""

import csv
import os

import numpy as np
import pyedflib
import edfio

HERE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "tests", "data", "edf")


def header(label, unit, rate, lo, hi):
    """One signal's header for pyedflib: the full 16-bit range over [lo, hi]."""
    return {"label": label, "dimension": unit, "sample_frequency": rate, "physical_min": lo,
            "physical_max": hi, "digital_min": -32768, "digital_max": 32767, "transducer": "",
            "prefilter": ""}


def mixed_rates(path):
    seconds = 10
    t200 = np.arange(seconds * 200) / 200.0
    t50 = np.arange(seconds * 50) / 50.0
    signals = [
        ("Flow", "L/s", 200, 0.03 * np.sin(2 * np.pi * t200 / 0.8), -0.05, 0.05),
        ("Pes", "hPa", 50, -2 + 1.5 * np.cos(2 * np.pi * t50 / 0.8), -4.0, 0.0),
        ("Vol", "mL", 200, 5 * (1 - np.cos(2 * np.pi * t200 / 0.8)), -1.0, 11.0),
    ]
    w = pyedflib.EdfWriter(path, len(signals), file_type=pyedflib.FILETYPE_EDFPLUS)
    headers = [header(label, unit, rate, lo, hi) for label, unit, rate, _, lo, hi in signals]
    w.setSignalHeaders(headers)
    w.writeSamples([s[3] for s in signals])
    w.writeAnnotation(4.0, 1.5, "Movement artefact")
    w.writeAnnotation(7.0, 2.0, "Central apnea")
    w.writeAnnotation(2.5, -1, "sigh")
    w.close()


def plain(path):
    t = np.arange(6 * 100) / 100.0
    flow = edfio.EdfSignal(20 * np.sin(2 * np.pi * t / 0.6), sampling_frequency=100, label="flow",
                           physical_dimension="ml/s", physical_range=(-25, 25))
    ppl = edfio.EdfSignal(-3 + np.cos(2 * np.pi * t / 0.6), sampling_frequency=100, label="ppl",
                          physical_dimension="cmH2O", physical_range=(-5, 0))
    edf = edfio.Edf([flow, ppl], data_record_duration=0.5)
    edf.write(path)


def lung(path, csv_path):
    with open(csv_path) as f:
        rows = list(csv.DictReader(f))
    flow = np.array([float(r["flow"]) for r in rows]) / 1000.0  # ml/s -> L/s
    ppl = np.array([float(r["ppl"]) for r in rows])
    volume = np.array([float(r["volume"]) for r in rows])
    signals = [("Flow", "L/s", flow), ("Paw-Pes", "cmH2O", ppl), ("Volume", "mL", volume)]
    w = pyedflib.EdfWriter(path, len(signals), file_type=pyedflib.FILETYPE_EDFPLUS)
    headers = []
    for label, unit, x in signals:
        pad = 0.05 * (x.max() - x.min())
        lo, hi = round(float(x.min() - pad), 4), round(float(x.max() + pad), 4)
        headers.append(header(label, unit, 100, lo, hi))
    w.setSignalHeaders(headers)
    w.writeSamples([s[2] for s in signals])
    w.writeAnnotation(12.0, 1.0, "Movement artefact")
    w.close()


if __name__ == "__main__":
    os.makedirs(HERE, exist_ok=True)
    mixed_rates(os.path.join(HERE, "pyedflib_mixed_rates.edf"))
    plain(os.path.join(HERE, "edfio_plain.edf"))
    lung(os.path.join(HERE, "lung_variable.edf"), os.path.join(HERE, "lung_variable.csv"))
    print("wrote", sorted(os.listdir(HERE)))
