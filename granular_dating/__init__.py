"""granular_dating: date catastrophic impacts from the dust cloud they leave.

The velocity distribution of a cooling granular gas of viscoelastic grains starts
Maxwellian at the impact and drifts in a characteristic way (the Sonine coefficient
``a2(t)``) while the gas cools (``T(t)``).  Measuring both over a window of time and
running the kinetic theory backwards dates the impact (Brilliantov & Pöschel,
"Granular Gases - the early stage", Lecture Notes in Physics, Springer 2001, p. 408).

Public entry points (imported lazily, so ``import granular_dating`` does no work):

* :func:`evolve` - forward models of ``a2(t)`` and ``T(t)/T0``;
* :class:`Cloud` - a dust cloud in physical units;
* :func:`fit` - Bayesian dating of observations;
* :func:`fit_many` - many fits on any ``concurrent.futures.Executor``;
* :class:`FitWarning` - the category of the warnings a fit emits (a ``UserWarning``).
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

_LAZY = {
    "evolve": ("granular_dating.kinetics", "evolve"),
    "Evolution": ("granular_dating.kinetics", "Evolution"),
    "available_models": ("granular_dating.kinetics", "available_models"),
    "Cloud": ("granular_dating.cloud.scene", "Cloud"),
    "Material": ("granular_dating.cloud.materials", "Material"),
    "fit": ("granular_dating.fitting", "fit"),
    "fit_many": ("granular_dating.fitting", "fit_many"),
    "Result": ("granular_dating.outputs.results", "Result"),
    "FitWarning": ("granular_dating.base.validation", "FitWarning"),
}

__all__ = sorted(_LAZY) + ["__version__"]


def __getattr__(name: str) -> Any:
    try:
        module, attr = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'granular_dating' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), attr)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return __all__
