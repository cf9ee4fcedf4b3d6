"""Deprecated alias of :mod:`granular_dating.cloud.scene` (warns once on import)."""

from granular_dating._deprecated import moved

moved(__name__, "granular_dating.cloud.scene")
