"""Reading TOML files, the number types of the schemas, and turning validation failures into
:class:`~uvms.errors.ConfigError`.

Shared by the vehicle description and the scenario: every error names the dotted field path
(``links[2].mass_kg``, ``obstacle.center_m[1]``) and what is allowed.

Numbers in a schema are finite and of a physical scale, ``|x| <= MAX_MAGNITUDE`` (:data:`Finite`,
:data:`Positive`, :data:`NonNegative` and the vectors of :func:`numbers`), unless the field's type says otherwise
(:data:`PositiveOrInf`: a limit that ``inf`` switches off). They are also strict: ``true`` or ``"0.3"`` is not a
number, and ``1.0`` is not an integer.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Annotated, Any, TypeVar

import pydantic
from pydantic import AfterValidator, BeforeValidator, Field

from uvms.errors import ConfigError

M = TypeVar("M", bound=pydantic.BaseModel)


class InvalidValue(ValueError):
    """Raised inside a schema validator: what is wrong and what is allowed, for the field being validated.

    ``field`` (optional) is a path relative to the model that raised it (``"simulation.dt_s"`` from the scenario's
    own validator); :func:`config_error` joins it to the location pydantic reports.
    """

    def __init__(self, problem: str, allowed: str | None = None, field: str = ""):
        super().__init__(problem)
        self.problem = problem
        self.allowed = allowed
        self.field = field


def _short(value: Any, limit: int = 60) -> str:
    """``repr(value)``, cut to ``limit`` characters (a message stays one readable line)."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


# --- number types ---------------------------------------------------------------------------------------------
MAX_MAGNITUDE = 1e15
"""No input number is larger in SI units (a link of 10^15 m, a gain of 10^15): beyond it a typo, not a value, and
the products of a few inputs (a link's volume, inertia, drag) would overflow."""


def _physical_scale(value: float) -> float:
    if abs(value) > MAX_MAGNITUDE:
        raise InvalidValue(f"got {value:g}", f"a number of magnitude at most {MAX_MAGNITUDE:g}")
    return value


Finite = Annotated[float, Field(strict=True, allow_inf_nan=False), AfterValidator(_physical_scale)]
"""A finite float of a physical scale (an integer is accepted and converted; NaN, ±inf, |x| > MAX_MAGNITUDE,
booleans and strings are not)."""
Positive = Annotated[Finite, Field(gt=0.0)]
NonNegative = Annotated[Finite, Field(ge=0.0)]
Integer = Annotated[int, Field(strict=True)]
"""An integer (``1.0``, ``true`` and ``"1"`` are not)."""

MAX_POSITION_M = 1e7  # a local NED frame ends well before 10,000 km (the Earth's radius is 6,371 km)


def _in_the_local_frame(value: float) -> float:
    if abs(value) > MAX_POSITION_M:
        raise InvalidValue(f"got {value:g} m", f"a coordinate of a local NED frame, |x| <= {MAX_POSITION_M:g} m")
    return value


class Section(pydantic.BaseModel):
    """A section of a config file: unknown keys are rejected, the values are frozen."""

    model_config = pydantic.ConfigDict(extra="forbid", frozen=True)


def _positive_or_inf(value: float) -> float:
    if not value > 0.0:  # also NaN
        raise InvalidValue(f"got {value!r}", "a number > 0, or inf to switch the check off")
    return value


PositiveOrInf = Annotated[float, Field(strict=True), AfterValidator(_positive_or_inf)]
"""A limit that is a positive number, or ``inf`` to switch it off (never NaN)."""


def numbers(length: int | None = None, element: Any = Finite, *, as_list: bool = False) -> Any:
    """The type of a vector of numbers: a list of ``element`` (default :data:`Finite`), of exactly ``length``
    entries when given (a tuple in the validated model unless ``as_list``).

    ``numbers(3)`` is an [x, y, z]; ``numbers(3, numbers(3))`` a 3×3 matrix; ``numbers()`` a list of any length
    whose length the builder checks against the vehicle. A bad entry is named by its index
    (``obstacle.center_m[1]``), a wrong length by the field.
    """

    def check_shape(value: Any) -> Any:
        if not isinstance(value, (list, tuple)):
            what = f"a list of {length} numbers" if length is not None else "a list of numbers"
            raise InvalidValue(f"got {_short(value)}", what)
        if length is not None and len(value) != length:
            raise InvalidValue(f"has {len(value)} entries", f"exactly {length}")
        return value

    if length is None or as_list:
        container: Any = list[element]
    else:
        container = tuple[(element,) * length]
    return Annotated[container, BeforeValidator(check_shape)]


Vec3 = numbers(3)
Position = numbers(3, Annotated[Finite, AfterValidator(_in_the_local_frame)])  # [x, y, z] m, inertial NED
Mat3 = numbers(3, Vec3)
Mat6 = numbers(6, numbers(6))


# --- files ----------------------------------------------------------------------------------------------------
def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file; anything that stops it (missing, a directory, unreadable, not UTF-8, not TOML) is a
    ConfigError naming the file and the problem."""
    path = Path(path)
    where = str(path)
    try:
        with path.open("rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise ConfigError(where, "file not found", "an existing TOML file") from None
    except IsADirectoryError:
        raise ConfigError(where, "is a directory, not a file", "a TOML file") from None
    except PermissionError:
        raise ConfigError(where, "permission denied: the file cannot be read", "a readable TOML file") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(
            where, f"not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at offset {exc.start})",
            "a UTF-8 encoded TOML file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(where, f"not valid TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(where, "not valid TOML: arrays or tables nested too deeply") from None
    except OSError as exc:
        raise ConfigError(where, f"cannot be read: {exc.strerror or exc}", "a readable TOML file") from None


# --- validation errors ----------------------------------------------------------------------------------------
def field_path(loc: tuple[Any, ...]) -> str:
    """('links', 2, 'mass_kg') -> 'links[2].mass_kg'."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "<root>"


_WRONG_TYPE = {
    "float_type": "a number",
    "int_type": "an integer",
    "bool_type": "true or false",
    "string_type": "a string",
    "list_type": "a list",
    "tuple_type": "a list",
    "model_type": "a table of keys",
    "dict_type": "a table of keys",
}
_BOUNDS = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<", "less_than_equal": "<="}


def config_error(exc: pydantic.ValidationError, prefix: str = "") -> ConfigError:
    """The first error of a pydantic ValidationError as a ConfigError with a field path and the allowed values."""
    err = exc.errors(include_url=False)[0]
    loc = tuple(p for p in err["loc"] if not (isinstance(p, str) and p.startswith("function-")))
    path = field_path(loc)
    kind = err["type"]
    ctx = err.get("ctx") or {}
    value = err.get("input")
    allowed = None
    if kind == "value_error" and isinstance(ctx.get("error"), InvalidValue):
        inner = ctx["error"]
        if inner.field:
            path = inner.field if path == "<root>" else f"{path}.{inner.field}"
        problem, allowed = inner.problem, inner.allowed
    elif kind == "extra_forbidden":
        problem = "unknown key"
        allowed = "the keys documented for this section"
    elif kind == "missing":
        problem = "required field is missing"
    elif kind == "finite_number":
        problem = f"got {value!r}"
        allowed = "a finite number"
    elif kind in _WRONG_TYPE:
        problem = f"got {_short(value)}"
        allowed = _WRONG_TYPE[kind]
    elif kind in _BOUNDS:
        problem = f"got {value!r}"
        allowed = f"a number {_BOUNDS[kind]} {next(iter(ctx.values())):g}"
    elif kind == "too_short":
        problem = f"has {ctx.get('actual_length', len(value) if isinstance(value, list) else '?')} entries"
        allowed = f"at least {ctx.get('min_length')}"
    elif kind == "literal_error":
        problem = f"got {_short(value)}"
        allowed = ctx.get("expected", "")
    else:
        problem = err["msg"]
        if "input" in err and not isinstance(value, dict):
            problem += f" (got {_short(value)})"
    if prefix:
        path = f"{prefix}.{path}" if path != "<root>" else prefix
    return ConfigError(path, problem, allowed)


def validate(model_type: type[M], data: dict[str, Any], prefix: str = "") -> M:
    """Validate ``data`` against ``model_type``; raise ConfigError on the first problem."""
    try:
        return model_type.model_validate(data)
    except pydantic.ValidationError as exc:
        raise config_error(exc, prefix) from None
