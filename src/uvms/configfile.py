"""Reading TOML files and turning validation failures into :class:`~uvms.errors.ConfigError`.

Shared by the vehicle description and the scenario: every error names the dotted field path
(``links[2].mass_kg``) and what is allowed.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any, TypeVar

import pydantic

from uvms.errors import ConfigError

M = TypeVar("M", bound=pydantic.BaseModel)


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file; a missing file or a syntax error is a ConfigError naming the file."""
    path = Path(path)
    try:
        with path.open("rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise ConfigError(str(path), "file not found", "an existing TOML file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(str(path), f"not valid TOML: {exc}") from None


def field_path(loc: tuple[Any, ...]) -> str:
    """('links', 2, 'mass_kg') -> 'links[2].mass_kg'."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "<root>"


def config_error(exc: pydantic.ValidationError, prefix: str = "") -> ConfigError:
    """The first error of a pydantic ValidationError as a ConfigError with a field path and the allowed values."""
    err = exc.errors(include_url=False)[0]
    loc = tuple(p for p in err["loc"] if not (isinstance(p, str) and p.startswith("function-")))
    path = field_path(loc)
    if prefix:
        path = f"{prefix}.{path}" if path != "<root>" else prefix
    kind = err["type"]
    ctx = err.get("ctx") or {}
    allowed = None
    if kind == "extra_forbidden":
        problem = "unknown key"
        allowed = "the keys documented for this section"
    elif kind == "missing":
        problem = "required field is missing"
    elif kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        problem = f"got {err.get('input')!r}"
        bound = next(iter(ctx.values()))
        sym = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<", "less_than_equal": "<="}[kind]
        allowed = f"a number {sym} {bound}"
    elif kind == "literal_error":
        problem = f"got {err.get('input')!r}"
        allowed = ctx.get("expected", "")
    else:
        problem = err["msg"]
        if "input" in err and not isinstance(err["input"], dict):
            problem += f" (got {err['input']!r})"
    return ConfigError(path, problem, allowed)


def validate(model_type: type[M], data: dict[str, Any], prefix: str = "") -> M:
    """Validate ``data`` against ``model_type``; raise ConfigError on the first problem."""
    try:
        return model_type.model_validate(data)
    except pydantic.ValidationError as exc:
        raise config_error(exc, prefix) from None
