"""Deprecated alias of :mod:`granular_dating.inference.modes` (warns once on import)."""

from granular_dating._deprecated import moved

moved(__name__, "granular_dating.inference.modes")
