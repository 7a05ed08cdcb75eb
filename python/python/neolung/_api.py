"""The package's implementation; `neolung` re-exports its public names (``__all__``)."""

from __future__ import annotations

import json
import math
import os
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _neolung
from ._neolung import SolveError, __version__

# The columns a recording holds, for every model: time, flow and the signals.
_RECORDING_COLUMNS = ("t", "flow", "ppl", "vrc", "vab", "volume")


PathLike = Union[str, "os.PathLike[str]"]

def _count(value: Any, name: str) -> int:
    """A non-negative whole number (samples, trajectories, seeds), refused as ValueError."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name}: a whole number, not {value!r}")
    if value < 0:
        raise ValueError(f"{name}: a non-negative whole number, not {value}")
    return int(value)


def _stretches(stretches: Optional[Sequence[Tuple[float, float]]]) -> Optional[List[Tuple[float, float]]]:
    """Stretches (t0, t1) as a list of float pairs."""
    if stretches is None:
        return None
    return [(float(a), float(b)) for a, b in stretches]


def _pairs(values: Any, name: str) -> Optional[List[Tuple[str, Any]]]:
    """A mapping or an iterable of (name, value) pairs as a list of pairs."""
    if values is None:
        return None
    try:
        return list(dict(values).items())
    except (TypeError, ValueError):
        raise ValueError(f"{name}: a mapping {{name: value}} or (name, value) pairs, "
                         f"not {values!r}") from None


def _names(params: Union[None, str, Iterable[str]]) -> Optional[List[str]]:
    if params is None:
        return None
    if isinstance(params, str):
        return [p.strip() for p in params.split(",") if p.strip()]
    return [str(p) for p in params]


def _array(values: Any, name: str) -> np.ndarray:
    if values is None:
        raise ValueError(f"{name}: an array of numbers, not None")
    raw = np.asarray(values)
    if np.iscomplexobj(raw):
        raise ValueError(f"{name}: real numbers, not complex ones")
    try:
        a = np.ascontiguousarray(raw.astype(np.float64))
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name}: an array of numbers ({e})") from None
    if a.ndim != 1:
        raise ValueError(f"{name}: a one-dimensional array of numbers, not shape {a.shape}")
    return a


class Simulation:
    """One solve: ``t`` (n_t,), ``x`` (n_t, n_x) states, ``y`` (n_t, n_y) observables."""

    def __init__(self, t: np.ndarray, x: np.ndarray, y: np.ndarray,
                 state_names: List[str], observable_names: List[str]) -> None:
        self.t = t
        self.x = x
        self.y = y
        self.state_names = state_names
        self.observable_names = observable_names
        self.onsets: Optional[np.ndarray] = None
        self.amplitudes: Optional[np.ndarray] = None

    def to_dataframe(self) -> Any:
        """The states and observables as a pandas DataFrame indexed by ``t`` (needs pandas)."""
        import pandas as pd

        cols = {n: self.x[:, k] for k, n in enumerate(self.state_names)}
        cols.update({n: self.y[:, k] for k, n in enumerate(self.observable_names)})
        return pd.DataFrame(cols, index=pd.Index(self.t, name="t"))

    def __repr__(self) -> str:
        return f"Simulation(n_t={len(self.t)}, states={self.state_names}, observables={self.observable_names})"


class Sensitivities(Simulation):
    """A solve with its sensitivities: besides ``t``, ``x`` and ``y``, ``sx`` (n_t, n_p, n_x) and
    ``sy`` (n_t, n_p, n_y), the plain derivatives ∂/∂μ_j (unscaled, parameter axis in the
    middle, as in AMICI); ``scaled()`` gives the paper's relative scaled matrix Ŝ."""

    def __init__(self, inner: Any) -> None:
        super().__init__(inner.t, inner.x, inner.y, inner.state_names, inner.observable_names)
        self._inner = inner
        self.sx = inner.sx
        self.sy = inner.sy
        self.parameter_names: List[str] = inner.parameter_names
        self.parameter_values: List[float] = inner.parameter_values
        self.method: str = inner.method
        self.wall_seconds: float = inner.wall_seconds

    def scaled(self, window: Tuple[float, float] = (2.0, 4.0)) -> np.ndarray:
        """Ŝ on ``window`` (s): rows observable by observable over the window's times (each
        observable scaled by its max |y| there), a column per parameter; the paper's 400 × 20
        for the default grid and parameters."""
        return self._inner.scaled(tuple(window))

    def __repr__(self) -> str:
        return (f"Sensitivities(method={self.method!r}, n_t={len(self.t)}, "
                f"params={len(self.parameter_names)}, sx={self.sx.shape}, sy={self.sy.shape})")


class Profile:
    """One parameter's profile likelihood, in pyPESTO's terms: ``x_path`` (n_points, n_fitted)
    the re-fitted parameter vectors (the profiled one fixed at each point), ``fval_path`` the
    costs rᵀr, ``ratio_path`` the likelihood ratios exp(−Δcost / 2σ̂²); ``interval`` the 95 %
    interval (``None`` on an open side), ``ends`` why each side ended, ``threshold`` the
    interval's threshold on Δcost/σ̂² (χ²₁,₀.₉₅ = 3.84, or χ²_q,0.95 where simultaneous)."""

    def __init__(self, raw: Dict[str, Any], names: List[str], sigma: float, cost: float) -> None:
        self.name: str = raw["name"]
        self.estimate: float = raw["estimate"]
        self.interval: Tuple[Optional[float], Optional[float]] = (raw["profile_low"], raw["profile_high"])
        self.ends: List[str] = [e["end"] for e in raw["ends"]]
        self.threshold: float = raw["threshold"]
        self.names = names
        points = raw["points"]
        x = np.empty((len(points), len(names)))
        for i, p in enumerate(points):
            for k, n in enumerate(names):
                x[i, k] = p["value"] if n == self.name else p["others"].get(n, math.nan)
        self.x_path = x
        self.fval_path = np.array([p["cost"] for p in points], dtype=float)
        scale = 2.0 * sigma * sigma if sigma and math.isfinite(sigma) and sigma > 0 else math.nan
        self.ratio_path = np.exp(-(self.fval_path - cost) / scale)
        self.better = raw.get("better")
        self.raw = raw

    def __repr__(self) -> str:
        return f"Profile({self.name!r}, estimate={self.estimate:.6g}, interval={self.interval})"


class FitResult:
    """A fit: ``estimate``, ``std_error``, ``ci_low``, ``ci_high`` (dicts by name; the CIs are
    Wald's 95 %), ``correlation`` (ndarray, in the order of ``names``), ``sigma`` (the residual
    SD of the scaled residuals), ``converged``, ``status``, ``warnings``; ``profile()`` the
    profile likelihoods."""

    def __init__(self, raw: Dict[str, Any], handle: Any) -> None:
        self._handle = handle
        self.raw = raw
        params = raw["params"]
        self.names: List[str] = [p["name"] for p in params]
        self.estimate: Dict[str, float] = {p["name"]: p["estimate"] for p in params}
        self.std_error: Dict[str, float] = {p["name"]: _num(p["std_error"]) for p in params}
        self.ci_low: Dict[str, float] = {p["name"]: _num(p["ci_low"]) for p in params}
        self.ci_high: Dict[str, float] = {p["name"]: _num(p["ci_high"]) for p in params}
        self.start: Dict[str, float] = {p["name"]: p["start"] for p in params}
        self.bounds: Dict[str, Tuple[float, float]] = {p["name"]: (p["lower"], p["upper"]) for p in params}
        corr = raw.get("correlation") or []
        self.correlation = np.array([[_num(v) for v in row] for row in corr], dtype=float).reshape(
            len(self.names), len(self.names)) if corr else np.full((len(self.names),) * 2, math.nan)
        self.sigma: float = _num(raw.get("sigma"))
        self.cost: float = _num(raw.get("cost"))
        self.converged: bool = bool(raw["converged"])
        self.status: str = raw["status"]
        self.iterations: int = raw["iterations"]
        self.warnings: List[str] = list(handle.warnings())

    def to_dict(self) -> Dict[str, Any]:
        """The command line's ``fit --json`` object."""
        return json.loads(json.dumps(self.raw))

    def to_dataframe(self) -> Any:
        """A row per fitted parameter: estimate, std_error, ci_low, ci_high, start, lower, upper
        (needs pandas)."""
        import pandas as pd

        rows = [{"estimate": self.estimate[n], "std_error": self.std_error[n],
                 "ci_low": self.ci_low[n], "ci_high": self.ci_high[n], "start": self.start[n],
                 "lower": self.bounds[n][0], "upper": self.bounds[n][1]} for n in self.names]
        return pd.DataFrame(rows, index=pd.Index(self.names, name="parameter"))

    def profile(
        self, params: Union[None, str, Iterable[str]] = None, simultaneous: bool = False
    ) -> Dict[str, Profile]:
        """Profile likelihoods of ``params`` (default: every fitted parameter; the mechanics of a
        breath-by-breath fit), re-fitting the others at each point. A dict by name.
        ``simultaneous``: 95 % intervals that hold together, the threshold χ²_q,0.95 of the q
        parameters profiled (else χ²₁,₀.₉₅, each alone)."""
        raw = json.loads(self._handle.profile(_names(params), bool(simultaneous)))
        return {p["name"]: Profile(p, self.names, self.sigma, self.cost) for p in raw["profiles"]}

    def identifiability(
        self, max_relative_width: float = 0.4, simultaneous: bool = False
    ) -> "Identifiability":
        """The identifiability verdict of every fitted parameter (a breath-by-breath fit's and a
        problem's: the shared mechanics), as ``fit --identifiability``: each classified from its
        profile (``identifiable`` when the 95 % profile interval is closed and at most
        ``max_relative_width`` × the estimate wide, ``one-sided``, ``non-identifiable``), the
        power law the data fix where one is not, checked by holding it, and for a regular fit
        what would fix it. ``simultaneous``: from simultaneous 95 % intervals (χ²_q,0.95 of the q
        profiled), as ``--simultaneous``. ``.to_dataframe()`` is the table."""
        raw = self._handle.identifiability(float(max_relative_width), bool(simultaneous))
        return Identifiability(json.loads(raw))

    def __repr__(self) -> str:
        est = ", ".join(f"{n}={self.estimate[n]:.4g}±{self.std_error[n]:.2g}" for n in self.names)
        return f"FitResult(converged={self.converged}, {est})"


class Identifiability:
    """A fit's identifiability verdict: ``classes`` (dict by name), ``params`` (each row of
    ``fit --identifiability --json``'s ``identifiability.params``), ``weakest`` (the direction
    the data know least, log-parameters), ``remedies`` (the design criteria of the fit's
    experiment and of each addition, or ``None``), ``threshold`` (the profiles'), ``raw`` the
    whole object."""

    def __init__(self, raw: Dict[str, Any]) -> None:
        self.raw = raw
        self.params: List[Dict[str, Any]] = raw["params"]
        self.classes: Dict[str, str] = {p["name"]: p["class"] for p in self.params}
        self.weakest: Dict[str, float] = {n: c for n, c in raw["weakest"]}
        self.remedies: Optional[Dict[str, Any]] = raw.get("remedies")
        self.threshold: float = raw["threshold"]

    def to_dataframe(self) -> Any:
        """A row per parameter: class, estimate, profile_low/high, wald_low/high, combination
        (text), combination_se, held_identifiable (needs pandas)."""
        import pandas as pd

        rows = []
        for p in self.params:
            c, h = p.get("combination"), p.get("held")
            rows.append({
                "class": p["class"], "estimate": p["estimate"],
                "profile_low": _num(p["profile_low"]), "profile_high": _num(p["profile_high"]),
                "wald_low": p["wald_low"], "wald_high": p["wald_high"],
                "combination": _combination(c) if c else None,
                "combination_se": _num(c["relative_se"]) if c else math.nan,
                "held_identifiable": h["identifiable"] if h else None,
            })
        return pd.DataFrame(rows, index=pd.Index([p["name"] for p in self.params], name="parameter"))

    def remedies_dataframe(self) -> Any:
        """The predicted relative SEs, a row per experiment (the fit's own first) and a column
        per parameter, with ``fixes`` (needs pandas; ``None`` without remedies)."""
        import pandas as pd

        if not self.remedies:
            return None
        experiments = [self.remedies["current"]] + self.remedies["additions"]
        rows = [{**{n: _num(se) for n, se in e["relative_se"]}, "fixes": e["fixes"]} for e in experiments]
        return pd.DataFrame(rows, index=pd.Index([e["name"] for e in experiments], name="experiment"))

    def __repr__(self) -> str:
        return f"Identifiability({self.classes})"


def _combination(c: Dict[str, Any]) -> str:
    """A power law as text: ``gamma · k^0.85``."""
    return " · ".join(n if abs(e - 1.0) < 1e-12 else f"{n}^{e:.2f}" for n, e in c["terms"])


class ProblemFitResult(FitResult):
    """A joint fit of a problem's conditions; ``conditions`` has each one's cost, samples and
    residual SDs (by observable too)."""

    def __init__(self, raw: Dict[str, Any], handle: Any) -> None:
        super().__init__(raw, handle)
        self.conditions: List[Dict[str, Any]] = raw["conditions"]


def _num(v: Any) -> float:
    return math.nan if v is None else float(v)


def _columns(data: Any) -> Dict[str, List[float]]:
    """A DataFrame or a mapping of arrays as a recording's columns: ``t``, ``flow`` and any of
    ``ppl``, ``vrc``, ``vab``, ``volume`` (names in any case)."""
    if hasattr(data, "columns") and hasattr(data, "__getitem__"):
        keys = [str(c) for c in data.columns]
        get = lambda k: data[k].to_numpy()  # noqa: E731
    elif isinstance(data, Mapping):
        keys = [str(k) for k in data.keys()]
        get = lambda k: data[k]  # noqa: E731
    else:
        raise ValueError("data must be a CSV path, a pandas DataFrame or a dict of arrays "
                         f"(t, flow and any of ppl, vrc, vab, volume), not {type(data).__name__}")
    lower = {k.lower(): k for k in keys}
    missing = [c for c in _RECORDING_COLUMNS[:2] if c not in lower]
    if missing:
        raise ValueError(f"data: required column(s) {', '.join(missing)} missing "
                         f"(columns: {', '.join(keys)}; units s, ml/s, cmH2O, ml)")
    return {c: _array(get(lower[c]), c).tolist() for c in _RECORDING_COLUMNS if c in lower}


def _data(data: Any) -> Dict[str, Any]:
    """A fit's recording as the compiled module takes it: a path or columns."""
    if isinstance(data, (str, os.PathLike)):
        return {"data": os.fspath(data)}
    return {"columns": _columns(data)}


class Model:
    """One scenario of a model with its parameter values.

    ``Model("low-none", model="lung", set={"gamma": 0.9}, initial_pel="published")``:
    ``model`` is ``"lung"`` (the seed paper's), ``"foster"`` or ``"taa"``; ``set`` overrides
    table values (in the table's units), ``initial_pel`` is ``"published"`` (the lung's
    default), ``"frc"`` (the static balance: the default of ``foster`` and ``taa``) or a number
    (cmH2O); ``rtol``/``atol`` the integrator's tolerances; ``volume`` observes every signal a
    recording may hold, the volume relative to FRC among them.
    """

    def __init__(self, scenario: str, model: str = "lung", set: Optional[Mapping[str, float]] = None,
                 initial_pel: Union[None, str, float] = None, rtol: Optional[float] = None,
                 atol: Optional[float] = None, volume: bool = False) -> None:
        self._m = _neolung.Model(scenario, model, dict(set) if set else None, initial_pel,
                                 rtol, atol, volume)
        self.model = self._m.model

    @property
    def scenario(self) -> str:
        return self._m.scenario

    @property
    def parameter_names(self) -> List[str]:
        return self._m.parameter_names

    @property
    def observable_names(self) -> List[str]:
        return self._m.observable_names

    @property
    def state_names(self) -> List[str]:
        return self._m.state_names

    @property
    def initial_pel(self) -> float:
        return self._m.initial_pel

    def parameter_values(self, names: Union[None, str, Iterable[str]] = None) -> Dict[str, float]:
        """The parameter values by name (all, or ``names``)."""
        return self._m.parameter_values(_names(names))

    def simulate(self, t: Sequence[float], breathing: Optional[PathLike] = None,
                 waveform: str = "sine", inspiratory_fraction: float = 0.4, seed: int = 2019,
                 period_cv: float = 0.15, amplitude_cv: float = 0.10,
                 sighs: Optional[Sequence[float]] = None,
                 pauses: Optional[Sequence[Tuple[float, float]]] = None) -> Simulation:
        """Solves at the output times ``t`` (s, non-decreasing, from 0).

        With ``breathing`` (as ``simulate --breathing``): ``"regular"``, ``"variable"`` (each
        breath's period and amplitude drawn with coefficients of variation ``period_cv`` and
        ``amplitude_cv``, sighs at the times ``sighs``, pauses ``(at, length)`` after the
        breaths holding the times ``at``, all from ``seed``) or a CSV file of marked breaths
        (``onset``, ``amplitude``, ``duration``), with ``waveform`` and
        ``inspiratory_fraction``; the simulation then
        starts from the static balance before the first breath and carries the pattern's
        ``onsets`` and ``amplitudes``.
        """
        if breathing is None:
            tt, x, y = self._m.simulate(_array(t, "t"))
            return Simulation(tt, x, y, self.state_names, self.observable_names)
        tt, x, y, onsets, amplitudes = self._m.simulate_breathing(
            _array(t, "t"), os.fspath(breathing), waveform, inspiratory_fraction, seed,
            period_cv, amplitude_cv, list(sighs) if sighs is not None else None,
            [(float(a), float(b)) for a, b in pauses] if pauses is not None else None)
        sim = Simulation(tt, x, y, self.state_names, self.observable_names)
        sim.onsets = np.array(onsets)
        sim.amplitudes = np.array(amplitudes)
        return sim

    def sensitivities(self, t: Sequence[float], params: Union[None, str, Iterable[str]] = None,
                      method: str = "ad", fd_step: Optional[float] = None,
                      error_control: bool = True) -> Sensitivities:
        """Sensitivities at ``t`` with respect to ``params`` (default: the model's analysed
        parameters of non-zero value, the lung's 20 in the paper's order; the lung's may include
        ``Pel0``) by ``method``: ``"ad"`` (exact, dual numbers), ``"fd"`` (the paper's forward
        differences) or ``"central"``."""
        return Sensitivities(self._m.sensitivities(_array(t, "t"), _names(params), method,
                                                   fd_step, error_control))

    def breaths(self, t_end: float = 5.0) -> List[Dict[str, Any]]:
        """Each whole breath's quantities over ``t_end`` s: ``VT``, ``VE``, ``PIF``,
        ``Ppl_swing``, ``EELV`` and, for ``taa``, the phase angle ``phase`` (degrees); ``None``
        where undefined."""
        return json.loads(self._m.breaths(t_end))["breaths"]

    def fit(self, data: Any = None, params: Union[None, str, Iterable[str]] = None,
            window: Optional[Tuple[float, float]] = None, jacobian: str = "ad",
            start: Union[None, str, Mapping[str, float]] = None,
            bounds: Optional[Mapping[str, Tuple[float, float]]] = None, solver: str = "scaled",
            breathing: str = "regular", waveform: str = "sine",
            inspiratory_fraction: Optional[float] = None, warmup: float = 3.0,
            min_apnea: float = 3.0, loss: str = "linear", loss_scale: float = 3.0,
            exclude: Optional[Sequence[Tuple[float, float]]] = None,
            channels: Optional[Mapping[str, str]] = None,
            exclude_annotations: Union[None, str, Sequence[str]] = None,
            volume_baseline: str = "linear") -> FitResult:
        """Fits a recording, as ``neolung fit --data`` (``data=None``: pseudo-data, as
        :meth:`pseudo_fit` with its defaults).

        ``data``: a CSV or EDF/EDF+ path, a pandas DataFrame or a dict of arrays with ``t`` (s), ``flow``
        (ml/s) and any of the model's signals: ``ppl`` (cmH2O), ``vrc``, ``vab`` (ml, taa's
        bands) and ``volume`` (ml above FRC), each fitted where the model observes it.
        ``params``: the fitted parameters (default the model's: the lung's γ, k, R_u,m,
        R_u,mult, A_mus, d_w). ``window``: the fitted samples, a ≤ t < b (default the model's,
        breaths 3 and 4: the lung's (2, 4); a breath-by-breath fit uses the whole recording).
        ``start``: ``"nominal"`` (the default for a recording), ``"perturbed"`` or values by name
        (the others nominal); ``bounds`` by name (the others 0.5–2 × the start). ``breathing``:
        ``"regular"``, ``"detect"`` or a CSV file of marked breaths, with ``waveform``
        (``"auto"``: each waveform fitted, the one of least BIC kept, each one's σ̂, BIC and
        iterations in ``raw["breathing"]["waveforms"]``),
        ``inspiratory_fraction``, ``warmup`` and ``min_apnea`` (the shortest pause, s, reported
        among ``breathing["apneas"]``). ``loss``: ``"linear"`` (least squares), ``"huber"``,
        ``"soft-l1"`` or ``"cauchy"`` (robust, as scipy's ``least_squares`` applies them, at
        ``loss_scale`` noise SDs of each signal), as ``fit --loss``. ``exclude``: stretches
        ``(t0, t1)`` left out of the residuals (artefacts), as ``fit --exclude``. ``channels``:
        an EDF file's channel for each signal, ``{"flow": "Flow", "ppl": "Pes[hPa]"}`` (a unit
        in brackets overrides the file's), as ``fit --channels``; ``exclude_annotations``: the
        texts of the EDF+ annotations whose stretches are left out, as
        ``fit --exclude-annotations``. ``volume_baseline``: under a recorded ``volume``,
        ``"linear"`` (an offset and a drift fitted with their SEs, ``volume_offset`` and
        ``volume_drift`` among the parameters: what a volume integrated from flow needs),
        ``"offset"`` or ``"none"``, as ``fit --volume-baseline``.
        """
        file_kw: Dict[str, Any] = dict(
            volume_baseline=volume_baseline,
            channels=list(channels.items()) if channels else None,
            exclude_annotations=[exclude_annotations] if isinstance(exclude_annotations, str)
            else (list(exclude_annotations) if exclude_annotations else None))
        if breathing != "regular":
            if start is not None or bounds:
                raise ValueError("start and bounds do not apply to a breath-by-breath fit: it "
                                 "starts at the scenario's values")
            raw = self._m.fit_breathing(
                os.fspath(breathing), params=_names(params),
                window=tuple(window) if window is not None else None, waveform=waveform,
                inspiratory_fraction=inspiratory_fraction, warmup=warmup, jacobian=jacobian,
                solver=solver, min_apnea=min_apnea, loss=loss, loss_scale=loss_scale,
                exclude=_stretches(exclude), **file_kw, **_data(data))
            return FitResult(json.loads(raw.to_json()), raw)
        if waveform != "sine" or inspiratory_fraction is not None:
            raise ValueError("waveform and inspiratory_fraction need breathing='detect' or a "
                             "file of marked breaths")
        # Values by name start the others at the model's values, as `fit --start NAME=VALUE`.
        kind, values = (start, None) if start is None or isinstance(start, str) else ("nominal", start)
        kw: Dict[str, Any] = dict(
            params=_names(params), window=tuple(window) if window is not None else None,
            jacobian=jacobian, start=kind, start_values=_pairs(values, "start"),
            bounds=[(k, tuple(v)) for k, v in _pairs(bounds, "bounds") or []] or None,
            solver=solver, loss=loss, loss_scale=loss_scale, exclude=_stretches(exclude), **file_kw)
        if data is not None:
            kw.update(_data(data))
        handle = self._m.fit(**kw)
        return FitResult(json.loads(handle.to_json()), handle)

    def pseudo_fit(self, params: Union[None, str, Iterable[str]] = None, noise: float = 0.01,
                   seed: int = 2019, noise_kind: str = "additive", jacobian: str = "ad",
                   start: Union[str, Mapping[str, float]] = "perturbed",
                   bounds: Optional[Mapping[str, Tuple[float, float]]] = None,
                   solver: str = "scaled") -> "FitResult":
        """Fits ``params`` (default the model's) to the model's own outputs on its window with
        noise (as ``neolung fit`` without ``--data``), from a perturbed start by default (values
        by name start the others at the model's values); one ``seed`` draws the noise and the
        start."""
        kind, values = (start, None) if isinstance(start, str) else ("nominal", start)
        handle = self._m.fit(params=_names(params), jacobian=jacobian, start=kind,
                             start_values=_pairs(values, "start"),
                             bounds=[(k, tuple(v)) for k, v in _pairs(bounds, "bounds") or []]
                             or None, solver=solver, noise=noise, noise_kind=noise_kind,
                             seed=seed)
        return FitResult(json.loads(handle.to_json()), handle)

    def __repr__(self) -> str:
        return f"Model({self.scenario!r}, model={self.model!r})"


def scenarios(model: str = "lung") -> Dict[str, Any]:
    """The scenarios, the parameter table (name, symbol, unit, nominal, role, domain), the
    derived quantities, the states and the observables, as ``neolung scenarios --model M
    --json``."""
    return json.loads(_neolung.scenarios(model))


def identify(scenarios: Union[str, Iterable[str]] = "all", method: str = "ad",
             subsets: Optional[str] = None, correlation_threshold: float = 0.95,
             rtol: Optional[float] = None, atol: Optional[float] = None,
             model: str = "lung") -> Dict[str, Any]:
    """The paper's identifiability analysis of ``model`` over ``scenarios`` (``"all"`` or
    names): per scenario the ranking, composite sensitivities and SVD/QR subset, and combined
    the average ranks, μ_sens and μ_est; as ``neolung identify --model M --json``. ``subsets``
    adds ``"correlation"``, ``"subspace"`` or ``"all"``."""
    names = scenarios if isinstance(scenarios, str) else ",".join(scenarios)
    return json.loads(_neolung.identify(model, names, method, subsets, correlation_threshold,
                                        rtol, atol))


class ResultDict(dict):
    """One quantity's indices, as SALib's ``ResultDict``: arrays over ``names`` — Sobol'
    ``S1``, ``S1_conf``, ``ST``, ``ST_conf``; Morris ``mu``, ``mu_star``, ``sigma``,
    ``mu_star_conf``; DGSM ``vi``, ``vi_conf``, ``dgsm``, ``dgsm_conf``. A ``_conf`` is the
    half-width of the 95 % bootstrap percentile interval."""

    def to_df(self) -> Any:
        """A DataFrame indexed by parameter, a column per index (needs pandas)."""
        import pandas as pd

        cols = {k: v for k, v in self.items() if k != "names" and isinstance(v, np.ndarray)}
        return pd.DataFrame(cols, index=pd.Index(self["names"], name="parameter"))


class GsaResult(dict):
    """Global sensitivity of one scenario: a :class:`ResultDict` per quantity; ``local`` the
    repeated local analysis (``None`` unless asked for): per parameter (``names``) how many
    points chose it (``in_subset``) and its composite-sensitivity rank at each (``ranks``,
    parameters × points), the numerical rank at each point (``numerical_rank``), and
    ``points`` and ``failed``; ``raw`` is the command line's JSON object."""

    def __init__(self, raw: Dict[str, Any]) -> None:
        super().__init__()
        self.raw = raw
        self.scenario: str = raw["scenario"]
        block = raw.get("local")
        self.local: Optional[Dict[str, Any]] = None if block is None else {
            "names": list(block["params"]),
            "points": int(block["points"]),
            "failed": int(block["failures"]["points"]),
            "in_subset": np.array(block["in_subset"], dtype=int),
            "numerical_rank": np.array(block["numerical_rank"], dtype=int),
            "ranks": np.array(block["ranks"], dtype=int).reshape(len(block["params"]), -1),
        }
        for method, convert in (("sobol", _sobol), ("morris", _morris), ("dgsm", _dgsm)):
            block = raw.get(method)
            if not block:
                continue
            for q in block["quantities"]:
                rd = self.setdefault(q["name"], ResultDict(names=list(block["inputs"])))
                rd.update(convert(q))

    def to_df(self) -> Any:
        """All quantities in one DataFrame indexed by (quantity, parameter) (needs pandas)."""
        import pandas as pd

        return pd.concat({q: rd.to_df() for q, rd in self.items()}, names=["quantity"])


def _estimates(intervals: List[Dict[str, Any]]) -> Tuple[np.ndarray, np.ndarray]:
    est = np.array([_num(i["estimate"]) for i in intervals])
    conf = np.array([0.5 * (_num(i["high"]) - _num(i["low"])) for i in intervals])
    return est, conf


def _sobol(q: Dict[str, Any]) -> Dict[str, np.ndarray]:
    s1, s1c = _estimates(q["first"])
    st, stc = _estimates(q["total"])
    return {"S1": s1, "S1_conf": s1c, "ST": st, "ST_conf": stc}


def _morris(q: Dict[str, Any]) -> Dict[str, np.ndarray]:
    ms, msc = _estimates(q["mu_star"])
    return {"mu": np.array([_num(v) for v in q["mu"]]), "mu_star": ms,
            "sigma": np.array([_num(v) for v in q["sigma"]]), "mu_star_conf": msc}


def _dgsm(q: Dict[str, Any]) -> Dict[str, np.ndarray]:
    vi, vic = _estimates(q["nu"])
    b, bc = _estimates(q["bound"])
    return {"vi": vi, "vi_conf": vic, "dgsm": b, "dgsm_conf": bc}


def gsa(scenario: str, method: str = "sobol", samples: int = 256, trajectories: int = 64,
        bootstrap: int = 1000, params: Union[str, Iterable[str]] = "all",
        range: Optional[Tuple[float, float]] = None, seed: int = 2019, model: str = "lung",
        levels: int = 4,
        box: Optional[Mapping[str, Tuple[float, float]]] = None,
        points: int = 64) -> GsaResult:
    """Global sensitivity of ``scenario``'s breath quantities, for any ``model``: ``method``
    ``"sobol"`` (N = ``samples`` rows, a power of two), ``"morris"`` (``trajectories``),
    ``"dgsm"`` (``samples`` points), ``"local"`` (the paper's ranking and SVD/QR subset
    repeated at ``points`` Latin-hypercube points of the box; :attr:`GsaResult.local`), a
    comma-separated list or ``"all"``. As
    ``neolung gsa --json``; the same ``seed`` gives the same numbers on any thread count.
    The box: ``box`` ({name: (lower, upper)}, the model's units; ``params`` then selects from
    it), or ``range`` (a, b) × the values of ``params``, or the model's default (the lung's
    0.5–1.5 × nominal; foster's 0.75–1.25; taa's authors'). The lung's quantities are of
    breath 4 with the misfit, the other models' of breath 5 (with the phase angle for
    ``taa``). ``levels``: the Morris grid's (even)."""
    samples, trajectories = _count(samples, "samples"), _count(trajectories, "trajectories")
    bootstrap, seed, levels = _count(bootstrap, "bootstrap"), _count(seed, "seed"), _count(levels, "levels")
    points = _count(points, "points")
    if box is not None and range is not None:
        raise ValueError("give either range or box, not both")
    p = params if isinstance(params, str) else ",".join(params)
    r = None if range is None else tuple(range)
    raw = json.loads(_neolung.gsa(model, scenario, method, samples, trajectories, bootstrap, p,
                                  r, seed, levels, _bounds(box), points))
    return GsaResult(raw)


def _bounds(box: Optional[Mapping[str, Tuple[float, float]]]) -> Optional[List[Tuple[str, float, float]]]:
    if box is None:
        return None
    out = []
    for k, v in box.items():
        if isinstance(v, (str, bytes)) or len(v) != 2:
            raise ValueError(f"box[{k!r}]: a pair (lower, upper), not {v!r}")
        out.append((str(k), float(v[0]), float(v[1])))
    return out


def design(candidates: PathLike, criterion: str = "d",
           model: Optional[str] = None) -> Dict[str, Any]:
    """Predicted precision of every candidate design of a candidates file (TOML), ranked by
    ``criterion`` (``"d"``, ``"a"``, ``"e"``, ``"me"``), as ``neolung design --json``; for any
    model (``model``, or the file's ``model`` key; default ``"lung"``)."""
    if model is not None and not isinstance(model, str):
        raise ValueError(f"model must be a model name, not {model!r}")
    return json.loads(_neolung.design(os.fspath(candidates), criterion, model))


def fit_problem(path: PathLike, rtol: Optional[float] = None,
                atol: Optional[float] = None,
                model: Optional[str] = None) -> ProblemFitResult:
    """Fits a problem file's conditions jointly (shared and per-condition parameters), as
    ``neolung fit --problem``; for any model (``model``, or the file's ``model`` key; default
    ``"lung"``)."""
    if model is not None and not isinstance(model, str):
        raise ValueError(f"model must be a model name, not {model!r}")
    handle = _neolung.fit_problem(os.fspath(path), model, rtol, atol)
    return ProblemFitResult(json.loads(handle.to_json()), handle)
