"""Type stubs of the compiled module (the classes users meet are in ``neolung``)."""

from os import PathLike
from typing import Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

class SolveError(RuntimeError): ...

class Sensitivities:
    @property
    def t(self) -> npt.NDArray[np.float64]: ...
    @property
    def x(self) -> npt.NDArray[np.float64]: ...
    @property
    def y(self) -> npt.NDArray[np.float64]: ...
    @property
    def sx(self) -> npt.NDArray[np.float64]: ...
    @property
    def sy(self) -> npt.NDArray[np.float64]: ...
    @property
    def parameter_names(self) -> List[str]: ...
    @property
    def parameter_values(self) -> List[float]: ...
    @property
    def state_names(self) -> List[str]: ...
    @property
    def observable_names(self) -> List[str]: ...
    @property
    def method(self) -> str: ...
    @property
    def steps(self) -> int: ...
    @property
    def wall_seconds(self) -> float: ...
    def scaled(self, window: Tuple[float, float] = (2.0, 4.0)) -> npt.NDArray[np.float64]: ...

class Fit:
    def to_json(self) -> str: ...
    def warnings(self) -> List[str]: ...
    def profile(self, params: Optional[List[str]] = None, simultaneous: bool = False) -> str: ...
    def identifiability(self, max_relative_width: float = 0.4, simultaneous: bool = False) -> str: ...

class ProblemFit:
    def to_json(self) -> str: ...
    def warnings(self) -> List[str]: ...
    def profile(self, params: Optional[List[str]] = None, simultaneous: bool = False) -> str: ...
    def identifiability(self, max_relative_width: float = 0.4, simultaneous: bool = False) -> str: ...

class Model:
    def __init__(
        self,
        scenario: str,
        model: str = "lung",
        set: Optional[Dict[str, float]] = None,
        initial_pel: Union[str, float, None] = None,
        rtol: Optional[float] = None,
        atol: Optional[float] = None,
        volume: bool = False,
    ) -> None: ...
    @property
    def model(self) -> str: ...
    @property
    def scenario(self) -> str: ...
    @property
    def parameter_names(self) -> List[str]: ...
    @property
    def observable_names(self) -> List[str]: ...
    @property
    def state_names(self) -> List[str]: ...
    @property
    def initial_pel(self) -> float: ...
    def parameter_values(self, names: Optional[List[str]] = None) -> Dict[str, float]: ...
    def simulate(
        self, t: npt.NDArray[np.float64]
    ) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
    def simulate_breathing(
        self,
        t: npt.NDArray[np.float64],
        breathing: str,
        waveform: str = "sine",
        inspiratory_fraction: float = 0.4,
        seed: int = 2019,
        period_cv: float = 0.15,
        amplitude_cv: float = 0.10,
        sighs: Optional[List[float]] = None,
        pauses: Optional[List[Tuple[float, float]]] = None,
    ) -> Tuple[
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
        List[float],
        List[float],
    ]: ...
    def sensitivities(
        self,
        t: npt.NDArray[np.float64],
        params: Optional[List[str]] = None,
        method: str = "ad",
        fd_step: Optional[float] = None,
        error_control: bool = True,
    ) -> Sensitivities: ...
    def breaths(self, t_end: float = 5.0) -> str: ...
    def fit(
        self,
        params: Optional[List[str]] = None,
        data: Optional[Union[str, PathLike[str]]] = None,
        columns: Optional[Dict[str, List[float]]] = None,
        window: Optional[Tuple[float, float]] = None,
        jacobian: str = "ad",
        start: Optional[str] = None,
        start_values: Optional[List[Tuple[str, float]]] = None,
        bounds: Optional[List[Tuple[str, Tuple[float, float]]]] = None,
        solver: str = "scaled",
        noise: float = 0.01,
        noise_kind: str = "additive",
        seed: int = 2019,
        loss: str = "linear",
        loss_scale: float = 3.0,
        exclude: Optional[List[Tuple[float, float]]] = None,
        channels: Optional[List[Tuple[str, str]]] = None,
        exclude_annotations: Optional[List[str]] = None,
    ) -> Fit: ...
    def fit_breathing(
        self,
        breathing: str,
        data: Optional[Union[str, PathLike[str]]] = None,
        columns: Optional[Dict[str, List[float]]] = None,
        params: Optional[List[str]] = None,
        window: Optional[Tuple[float, float]] = None,
        waveform: str = "sine",
        inspiratory_fraction: Optional[float] = None,
        warmup: float = 3.0,
        jacobian: str = "ad",
        solver: str = "scaled",
        min_apnea: float = 3.0,
        loss: str = "linear",
        loss_scale: float = 3.0,
        exclude: Optional[List[Tuple[float, float]]] = None,
        channels: Optional[List[Tuple[str, str]]] = None,
        exclude_annotations: Optional[List[str]] = None,
    ) -> Fit: ...

def scenarios(model: str = ...) -> str: ...
def identify(
    model: str = "lung",
    scenarios: str = "all",
    method: str = "ad",
    subsets: Optional[str] = None,
    correlation_threshold: float = 0.95,
    rtol: Optional[float] = None,
    atol: Optional[float] = None,
) -> str: ...
def gsa(
    scenario: str,
    method: str = "sobol",
    samples: int = 256,
    trajectories: int = 64,
    bootstrap: int = 1000,
    params: str = "all",
    range: Tuple[float, float] = (0.5, 1.5),
    seed: int = 2019,
    levels: int = 4,
    bounds: Optional[List[Tuple[str, float, float]]] = None,
) -> str: ...
def design(candidates: Union[str, PathLike[str]], criterion: str = "d") -> str: ...
def fit_problem(
    path: Union[str, PathLike[str]], rtol: Optional[float] = None, atol: Optional[float] = None
) -> ProblemFit: ...
