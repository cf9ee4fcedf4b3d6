"""The model options of a fit as a result records them (the DataTree's ``model_options``
attribute, JSON) and back.

A restitution law (``model_options["law"]``, :mod:`granular_dating.physics.laws`) is written
as its record (:meth:`record`: kind, parameters as ``"value unit"`` strings at full
precision) and rebuilt from it on reading (:func:`granular_dating.physics.laws.law_from_record`),
so a saved result draws its model curves with the law it was fitted with.  Any other option
JSON does not know is written as its ``repr`` (descriptive only).
"""

from __future__ import annotations

import json
from typing import Any

from ..physics.laws import law_from_record


def _option_json(value: Any) -> Any:
    """A model option that JSON does not know: a restitution law's record, else its repr."""
    record = getattr(value, "record", None)
    return record() if callable(record) else repr(value)


def encode(options: dict[str, Any] | None) -> str:
    """The options as the JSON text a result stores."""
    return json.dumps(dict(options or {}), default=_option_json)


def decode(text: str | None) -> dict[str, Any]:
    """The options of :func:`encode`'s text, the restitution law rebuilt from its record.

    Raises
    ------
    InputError
        If a recorded law cannot be rebuilt (a damaged result).
    """
    options = json.loads(text or "{}") or {}
    if isinstance(options.get("law"), dict):
        options["law"] = law_from_record(options["law"])
    return options


def label(options: dict[str, Any]) -> str:
    """``"key=value, ..."`` of the options for a title (a law by its kind)."""
    return ", ".join(f"{k}={getattr(v, 'kind', v)}" for k, v in options.items())


__all__ = ["encode", "decode", "label"]
