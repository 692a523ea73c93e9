"""``--vary KEY=DIST``: which scenario key a sweep varies, and how.

DIST is ``uniform(a, b)``, ``normal(mean, std)``, ``loguniform(a, b)``, a TOML list to pick from
(``[0.2, 0.3, 0.4]``, ``["paper", "robust"]``, ``[[-1.2, -0.5, 0.2], [-1.0, -0.6, 0.3]]``), ``@FILE``: the list
``values = [...]`` of a TOML file to pick from (long lists: the obstacle placements of a safety study), or
``grid(LIST)``: the list's values in turn, by run index rather than at random. Several grid variations make their
Cartesian product (the last one given varies fastest): ``--runs`` equal to the product runs each point once, a
multiple of it repeats the grid, each repetition with its own seeds. KEY is any scenario key, optionally with an
index into a vector key: ``obstacle.center_m[1]=uniform(-0.8, -0.3)``.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass

import numpy as np

from uvms.errors import ConfigError

_CALL = re.compile(r"^\s*(uniform|normal|loguniform)\s*\(\s*([^,()]+)\s*,\s*([^,()]+)\s*\)\s*$")
_GRID = re.compile(r"^\s*grid\s*\((.*)\)\s*$", re.DOTALL)
_KEY = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*)*)(?:\[(\d+)\])?$")


@dataclass(frozen=True)
class Variation:
    """One varied key: ``key`` (dotted), optional vector ``index``, and the distribution."""

    key: str
    index: int | None
    kind: str  # "uniform", "normal", "loguniform", "choice", "grid"
    a: float = 0.0
    b: float = 0.0
    choices: tuple = ()
    source: str = ""  # the file of an @FILE list

    @property
    def column(self) -> str:
        """Column name in runs.csv."""
        return self.key if self.index is None else f"{self.key}[{self.index}]"

    def grid_value(self, index: int, stride: int):
        """A grid variation's value for run ``index``, its values changing every ``stride`` runs."""
        return self.choices[(index // stride) % len(self.choices)]

    def sample(self, rng: np.random.Generator):
        if self.kind == "grid":
            raise ValueError("a grid variation takes its value by run index (grid_value)")
        if self.kind == "uniform":
            return float(rng.uniform(self.a, self.b))
        if self.kind == "normal":
            return float(rng.normal(self.a, self.b))
        if self.kind == "loguniform":
            return float(math.exp(rng.uniform(math.log(self.a), math.log(self.b))))
        return self.choices[int(rng.integers(len(self.choices)))]


def parse_variation(item: str) -> Variation:
    """Parse one ``KEY=DIST``; a ConfigError says what is wrong and what is allowed."""
    allowed = ("KEY=uniform(a,b), KEY=normal(mean,std), KEY=loguniform(a,b), KEY=[v1, v2, ...], KEY=@FILE or "
               "KEY=grid([v1, ...])")
    if "=" not in item:
        raise ConfigError("--vary", f"{item!r} is not KEY=DIST", allowed)
    key_text, dist = (s.strip() for s in item.split("=", 1))
    m = _KEY.match(key_text)
    if not m:
        raise ConfigError("--vary", f"bad key {key_text!r}", "a dotted scenario key, e.g. obstacle.radius_m or "
                          "obstacle.center_m[0]")
    key, index = m.group(1), (int(m.group(2)) if m.group(2) is not None else None)
    grid = _GRID.match(dist)
    if grid:
        try:
            value = tomllib.loads(f"v = {grid.group(1)}")["v"]
        except tomllib.TOMLDecodeError:
            value = None
        if not isinstance(value, list) or not value:
            raise ConfigError(f"--vary {key_text}", f"{dist!r}: grid takes a non-empty list", allowed)
        return Variation(key, index, "grid", choices=tuple(_freeze(v) for v in value))
    call = _CALL.match(dist)
    if call:
        kind = call.group(1)
        try:
            a, b = float(call.group(2)), float(call.group(3))
        except ValueError:
            raise ConfigError(f"--vary {key_text}", f"{dist!r}: the arguments must be numbers", allowed) from None
        if not (math.isfinite(a) and math.isfinite(b)):
            raise ConfigError(f"--vary {key_text}", f"{dist}: the arguments must be finite numbers", allowed)
        if kind in ("uniform", "loguniform") and not a < b:
            raise ConfigError(f"--vary {key_text}", f"{dist}: needs a < b", allowed)
        if kind == "loguniform" and a <= 0.0:
            raise ConfigError(f"--vary {key_text}", f"{dist}: needs a > 0", allowed)
        if kind == "normal" and b < 0.0:
            raise ConfigError(f"--vary {key_text}", f"{dist}: the standard deviation must be >= 0", allowed)
        return Variation(key, index, kind, a, b)
    if dist.startswith("@"):
        path = dist[1:].strip()
        try:
            with open(path, "rb") as f:
                values = tomllib.load(f).get("values")
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise ConfigError(f"--vary {key_text}", f"cannot read {path!r}: {exc}",
                              "a TOML file with values = [v1, v2, ...]") from None
        if not isinstance(values, list) or not values:
            raise ConfigError(f"--vary {key_text}", f"{path!r} has no non-empty list 'values'",
                              "a TOML file with values = [v1, v2, ...]")
        return Variation(key, index, "choice", choices=tuple(_freeze(v) for v in values), source=path)
    try:
        value = tomllib.loads(f"v = {dist}")["v"]
    except tomllib.TOMLDecodeError:
        value = None
    if not isinstance(value, list) or not value:
        raise ConfigError(f"--vary {key_text}", f"unknown distribution {dist!r}", allowed)
    return Variation(key, index, "choice", choices=tuple(_freeze(v) for v in value))


def _freeze(v):
    return tuple(_freeze(x) for x in v) if isinstance(v, list) else v


def toml_value(v) -> str:
    """A sampled value in TOML syntax (for ``--set``)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return '"' + v.replace('"', '\\"') + '"'
    return "[" + ", ".join(toml_value(x) for x in v) + "]"
