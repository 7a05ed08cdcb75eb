"""neolung from Python: exact parameter sensitivities, identifiability and fits of the
respiratory-mechanics model of the extremely preterm infant (Ellwein Fix et al.).

Shapes follow AMICI (``x`` (n_t, n_x), ``sx`` (n_t, n_p, n_x)), fit and profile results
pyPESTO, global sensitivity SALib's ``ResultDict``. Units are the model's: s, ml, ml/s, cmH2O.

>>> import numpy as np, neolung
>>> m = neolung.Model("low-none")
>>> sim = m.simulate(np.linspace(0.0, 5.0, 501))
>>> sim.x.shape
(501, 4)
"""

from ._api import (  # noqa: F401 (re-exported)
    Model,
    Simulation,
    Sensitivities,
    FitResult,
    ProblemFitResult,
    Profile,
    Identifiability,
    ResultDict,
    GsaResult,
    SolveError,
    scenarios,
    identify,
    gsa,
    design,
    fit_problem,
)
from ._neolung import __version__

__all__ = [
    "Model",
    "Simulation",
    "Sensitivities",
    "FitResult",
    "ProblemFitResult",
    "Profile",
    "Identifiability",
    "ResultDict",
    "GsaResult",
    "SolveError",
    "scenarios",
    "identify",
    "gsa",
    "design",
    "fit_problem",
    "__version__",
]

# The public classes say they are neolung's (repr, help, pickling), not the private module's.
for _name in __all__:
    _obj = globals()[_name]
    if isinstance(_obj, type) and _obj.__module__ == "neolung._api":
        _obj.__module__ = "neolung"
del _name, _obj
