"""Deprecated alias of :mod:`granular_dating.fitting` and :mod:`granular_dating.inference.sampling`
(warns once on import)."""

from granular_dating._deprecated import split

split(__name__, ("granular_dating.fitting", "granular_dating.inference.sampling"))
