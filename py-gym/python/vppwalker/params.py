"""Model parameter sets as dicts / JSON, both ways (validated by the Rust core)."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Mapping, Union

from . import _core
from .errors import ParameterError

ParamsLike = Union[Mapping[str, Any], str, "os.PathLike[str]"]

__all__ = ["default", "load", "to_json", "save", "reflex_names", "reflex_bounds"]


def default() -> dict[str, Any]:
    """The GH2010 default parameter set (nested dict: body, ground, ..., reflex)."""
    return json.loads(_core.default_params_json())


def _check(d: Any, where: str) -> dict[str, Any]:
    if not isinstance(d, Mapping):
        raise ParameterError(f"{where}: a parameter set must be a JSON object, got {type(d).__name__}")
    try:
        text = json.dumps(d, allow_nan=False)
    except (TypeError, ValueError) as e:
        raise ParameterError(f"{where}: not plain JSON: {e}") from None
    return json.loads(_core.check_params_json(text))


def load(params: ParamsLike) -> dict[str, Any]:
    """A full, validated parameter dict from a dict (missing keys take defaults), JSON text
    or a path to a JSON file. Raises ParameterError naming the problem."""
    if isinstance(params, Mapping):
        return _check(params, "params")
    if isinstance(params, str) and params.lstrip().startswith("{"):
        try:
            d = json.loads(params)
        except json.JSONDecodeError as e:
            raise ParameterError(f"params JSON: {e}") from None
        return _check(d, "params")
    if isinstance(params, (str, os.PathLike)):
        path = Path(params)
        try:
            text = path.read_text()
        except OSError as e:
            raise ParameterError(f"cannot read parameter file {str(path)!r}: {e}") from None
        try:
            d = json.loads(text)
        except json.JSONDecodeError as e:
            raise ParameterError(f"parameter file {str(path)!r}: {e}") from None
        return _check(d, str(path))
    raise ParameterError(f"params must be a dict, JSON text or a path, got {type(params).__name__}")


def to_json(params: ParamsLike) -> str:
    """Validated JSON text of a parameter set."""
    return json.dumps(load(params), indent=2)


def save(params: ParamsLike, path: "str | os.PathLike[str]") -> None:
    """Write a validated parameter set to a JSON file."""
    Path(path).write_text(to_json(params))


def reflex_names() -> list[str]:
    """The 27 reflex parameter names in flat order."""
    return list(_core.reflex_params()[0])


def reflex_bounds() -> dict[str, tuple[float, float]]:
    """Bounds of each reflex parameter."""
    names, bounds = _core.reflex_params()
    return {n: (float(b[0]), float(b[1])) for n, b in zip(names, bounds)}
