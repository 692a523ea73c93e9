"""Your own controller and sensors in the loop: the protocol, the loading of ``module:Class``, the boundary checks.

A **controller** is a class built as ``Class(model, options)``: ``model`` is the scenario's controller model
(:class:`~uvms.model.vehicle.VehicleModel`), ``options`` the ``[controller.options]`` table as a dict. The loop
calls ``reset()`` before every run and episode, then ``compute(t, q, zeta, refs)`` once per control period:
``refs`` maps task names to the mission's :class:`~uvms.control.tasks.base.TaskReference` s (the camera's IBVS
twist already added to its task's velocity reference), and the result is τ (an nv array: the base wrench in the
base frame, then the joint torques), or a :class:`~uvms.sim.control.ControlStep` with its set-based bookkeeping
for the log (a class that keeps set tasks names them in ``set_task_names``).

A **sensor** is a class built the same way (``model`` is the plant's: the vehicle as it is), with ``reset()`` and
``measure(t, q, zeta)``, which returns a dict of named arrays (or numbers), logged under the sensor's name
(``<name>_<key>`` for a number, ``<name>_<key>_<i>`` for the entries of an array). The shapes are taken from a
first call at the initial state while the loop is built, after which ``reset()`` is called again. The mission may
route an output into a task's references (``route``).

Both are named by a *spec*, ``"package.module:Class"`` or ``"path/to/file.py:Class"`` (a file relative to the
scenario file, else to the working directory; while it loads, its folder is on the import path), in a scenario file (``controller.plugin``, ``[[sensors]]``), on
the command line (``--set controller.plugin=...``), in a sweep (every worker imports the same spec) or from
Python (``Simulation.from_scenario(..., controller=obj)``).

Everything a part of the user's returns is checked before any kernel reads it (:func:`checked_torque`,
:func:`checked_outputs`): an exception, NaN, inf, the wrong shape or type ends the run as failed, with a
:class:`~uvms.errors.PluginError` that names the part and what it returned.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from uvms.errors import ConfigError, PluginError
from uvms.sim import channels as ch
from uvms.sim.control import ControlStep


def resolve_spec(spec: str, base_dir: str | Path | None = None, field_name: str = "plugin") -> str:
    """``spec`` with a file path made absolute: relative to ``base_dir`` (the scenario file's folder) when the
    file is there, else to the working directory. A module spec is returned as it is."""
    path, cls = _split(spec, field_name)
    if not _is_file_spec(path):
        return spec
    candidates = ([Path(base_dir) / path] if base_dir is not None else []) + [Path.cwd() / path]
    for candidate in candidates:
        if candidate.is_file():
            return f"{candidate.resolve()}:{cls}"
    raise ConfigError(field_name, f"no file {path!r} (looked in {', '.join(str(c.parent) for c in candidates)})",
                      "'path/to/file.py:Class' relative to the scenario file or the working directory")


def load_class(spec: str, field_name: str = "plugin") -> type:
    """The class a spec names (``module:Class`` or ``file.py:Class``)."""
    path, name = _split(spec, field_name)
    try:
        if _is_file_spec(path):
            module = _module_of_file(Path(path), field_name)
        else:
            module = importlib.import_module(path)
    except ConfigError:
        raise
    except Exception as exc:  # noqa: BLE001  (any error importing the user's module is the user's to see)
        raise ConfigError(field_name, f"cannot import {path!r}: {type(exc).__name__}: {exc}",
                          "an importable module or a Python file") from None
    cls = getattr(module, name, None)
    if cls is None:
        known = sorted(n for n in vars(module) if not n.startswith("_") and isinstance(getattr(module, n), type))
        raise ConfigError(field_name, f"{path!r} has no {name!r}", f"one of {known}" if known else "a class in it")
    return cls


def build_part(spec: str, model, options: Mapping | None, field_name: str):
    """``Class(model, options)`` of a spec; a ConfigError naming the field when it cannot be built."""
    cls = load_class(spec, field_name)
    try:
        return cls(model, dict(options or {}))
    except Exception as exc:  # noqa: BLE001
        raise ConfigError(field_name, f"{spec} could not be built: {type(exc).__name__}: {exc}",
                          "a class built as Class(model, options)") from None


def _split(spec: str, field_name: str) -> tuple[str, str]:
    if not isinstance(spec, str) or spec.count(":") < 1 or not spec.rpartition(":")[2].isidentifier():
        raise ConfigError(field_name, f"got {spec!r}", "'package.module:Class' or 'path/to/file.py:Class'")
    path, _, cls = spec.rpartition(":")
    if not path:
        raise ConfigError(field_name, f"got {spec!r}", "'package.module:Class' or 'path/to/file.py:Class'")
    return path, cls


def _is_file_spec(path: str) -> bool:
    return path.endswith(".py") or "/" in path or "\\" in path


def _module_of_file(path: Path, field_name: str):
    """The module of a Python file, imported once per file (under a name of its own)."""
    if not path.is_file():
        raise ConfigError(field_name, f"no file {str(path)!r}", "an existing Python file")
    path = path.resolve()
    name = f"uvms_plugin_{path.stem}_{hashlib.sha1(str(path).encode()).hexdigest()[:10]}"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    sys.path.insert(0, str(path.parent))  # (while it loads: a plug-in may import the files beside it)
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    finally:
        sys.path.remove(str(path.parent))
    return module


# --- boundary checks ---------------------------------------------------------------------------------------------
def _name_of(obj) -> str:
    return getattr(obj, "spec", None) or type(obj).__qualname__


def _finite_or_error(what: str, value: np.ndarray, t: float) -> None:
    if np.all(np.isfinite(value)):
        return
    bad = np.flatnonzero(~np.isfinite(value.reshape(-1)))
    kind = "NaN" if np.isnan(value.reshape(-1)[bad[0]]) else "inf"
    raise PluginError(f"{what} returned {kind} at t = {t:.3f} s (entries {', '.join(str(int(i)) for i in bad[:6])}"
                      f"{', …' if len(bad) > 6 else ''} of {value.size})")


def checked_torque(controller, value, nv: int, t: float, n_set: int) -> ControlStep:
    """A controller's result as a :class:`ControlStep`, checked: τ of shape (nv,), finite."""
    what = f"the controller {_name_of(controller)}"
    step = value if isinstance(value, ControlStep) else ControlStep(value)
    try:
        tau = np.asarray(step.tau, dtype=float)
    except (TypeError, ValueError) as exc:
        raise PluginError(f"{what} returned {type(step.tau).__name__} at t = {t:.3f} s, not an array of {nv} "
                          f"numbers ({exc})") from None
    if tau.shape != (nv,):
        raise PluginError(f"{what} returned an array of shape {tau.shape} at t = {t:.3f} s (expected ({nv},): the "
                          "base wrench in the base frame, then the joint torques)")
    _finite_or_error(what, tau, t)
    for name, shape in (("set_values", (n_set, 3)), ("set_active", (n_set,)), ("excluded", (n_set,))):
        entry = getattr(step, name)
        if entry is not None and np.shape(entry) != shape:
            raise PluginError(f"{what} returned {name} of shape {np.shape(entry)} at t = {t:.3f} s (expected "
                              f"{shape}: one per set task it names in set_task_names)")
    step.tau = np.ascontiguousarray(tau)
    return step


def checked_outputs(sensor, value, shapes: Mapping[str, tuple] | None, t: float) -> dict[str, np.ndarray]:
    """A sensor's outputs, checked: a dict of finite arrays (of the shapes of its first call, when given)."""
    what = f"the sensor {_name_of(sensor)}"
    if not isinstance(value, Mapping):
        raise PluginError(f"{what} returned {type(value).__name__} at t = {t:.3f} s, not a dict of named arrays")
    out = {}
    for key, entry in value.items():
        if not isinstance(key, str) or not key.isidentifier():
            raise PluginError(f"{what} returned an output named {key!r} at t = {t:.3f} s (names are identifiers)")
        try:
            array = np.asarray(entry, dtype=float)
        except (TypeError, ValueError):
            raise PluginError(f"{what} returned {key!r} = {type(entry).__name__} at t = {t:.3f} s, not numbers") \
                from None
        if shapes is not None and key in shapes and array.shape != shapes[key]:
            raise PluginError(f"{what} returned {key!r} of shape {array.shape} at t = {t:.3f} s (expected "
                              f"{shapes[key]}, as at its first call)")
        _finite_or_error(f"{what} ({key!r})", array, t)
        out[key] = array
    if shapes is not None and set(out) != set(shapes):
        missing, extra = sorted(set(shapes) - set(out)), sorted(set(out) - set(shapes))
        raise PluginError(f"{what} returned other outputs at t = {t:.3f} s than at its first call "
                          f"(missing {missing}, new {extra})")
    return out


# --- the parts ----------------------------------------------------------------------------------------------------
@dataclass(eq=False)
class PluginController:
    """A controller of the user's (module docstring) as a loop part. ``spec`` names it in messages."""

    controller: object
    nv: int
    spec: str = ""
    name: str = "controller"

    def __post_init__(self):
        for method in ("reset", "compute"):
            if not callable(getattr(self.controller, method, None)):
                raise ConfigError("controller.plugin", f"{self.spec or type(self.controller).__name__} has no "
                                  f"{method}() method", "reset() and compute(t, q, zeta, refs)")
        self.spec = self.spec or type(self.controller).__qualname__
        self.set_task_names = tuple(getattr(self.controller, "set_task_names", ()))
        from uvms.control.tasks.distance import SphereDistanceTask

        self.columns = tuple(ch.set_task_columns(self.set_task_names,
                                                 [SphereDistanceTask.quantity] * len(self.set_task_names)))
        self.logged_levels = ()
        self.observer = None

    compiled = False
    needs_python = True

    def reset(self) -> None:
        try:
            self.controller.reset()
        except Exception as exc:  # noqa: BLE001
            raise PluginError(f"the controller {self.spec} raised in reset(): {type(exc).__name__}: {exc}") from None

    def freeze_compensation(self, frozen: bool) -> None:
        """(A mission's phase may freeze a built-in controller's compensation of τ̂_ext; a plug-in has none.)"""

    def python_state(self) -> None:
        return None

    def restore_python_state(self, state) -> None:
        """(A plug-in keeps its own state: a snapshot does not cover it.)"""

    def compute(self, t: float, q, zeta, refs) -> ControlStep:
        try:
            value = self.controller.compute(t, q.copy(), zeta.copy(), refs)
        except Exception as exc:  # noqa: BLE001  (the user's code: its error ends the run, named)
            raise PluginError(f"the controller {self.spec} raised at t = {t:.3f} s: {type(exc).__name__}: {exc}") \
                from None
        return checked_torque(self, value, self.nv, t, len(self.set_task_names))


@dataclass(eq=False)
class PluginSensor:
    """A sensor of the user's (module docstring) as a loop part: ``name`` prefixes its columns; ``route`` maps
    a task name to the outputs added to its references, {"task": ..., "velocity": key, "acceleration": key}."""

    sensor: object
    name: str
    spec: str = ""
    route: Mapping | None = None
    shapes: dict = field(default_factory=dict)

    def __post_init__(self):
        for method in ("reset", "measure"):
            if not callable(getattr(self.sensor, method, None)):
                raise ConfigError(f"sensors.{self.name}.plugin", f"{self.spec or type(self.sensor).__name__} has "
                                  f"no {method}() method", "reset() and measure(t, q, zeta)")
        self.spec = self.spec or type(self.sensor).__qualname__
        if not self.name.isidentifier():
            raise ConfigError("sensors.name", f"got {self.name!r}", "an identifier (it prefixes the columns)")

    def discover(self, q0, zeta0) -> None:
        """The shapes of the outputs, from a first call at the initial state (then ``reset()`` again)."""
        self.reset()
        out = checked_outputs(self, self._call(0.0, q0, zeta0), None, 0.0)
        self.shapes = {k: v.shape for k, v in out.items()}
        if self.route:
            for key in ("velocity", "acceleration"):
                out_key = self.route.get(key)
                if out_key is not None and self.shapes.get(out_key) is None:
                    raise ConfigError(f"sensors.{self.name}.route.{key}", f"no output {out_key!r}",
                                      f"one of {sorted(self.shapes)}")
        self.reset()
        cols = []
        for key, shape in self.shapes.items():
            size = int(np.prod(shape)) if shape else 1
            cols += [f"{self.name}_{key}"] if shape == () else ch.expand(f"{self.name}_{key}", size)
        self.columns = tuple(cols)
        self.size = len(cols)

    def reset(self) -> None:
        try:
            self.sensor.reset()
        except Exception as exc:  # noqa: BLE001
            raise PluginError(f"the sensor {self.spec} raised in reset(): {type(exc).__name__}: {exc}") from None

    def _call(self, t, q, zeta):
        try:
            return self.sensor.measure(t, q.copy(), zeta.copy())
        except Exception as exc:  # noqa: BLE001
            raise PluginError(f"the sensor {self.spec} raised at t = {t:.3f} s: {type(exc).__name__}: {exc}") \
                from None

    def measure(self, t: float, q, zeta) -> dict[str, np.ndarray]:
        return checked_outputs(self, self._call(t, q, zeta), self.shapes, t)

    def row_values(self, outputs: Mapping[str, np.ndarray]) -> np.ndarray:
        return np.concatenate([np.asarray(outputs[k], dtype=float).reshape(-1) for k in self.shapes]) \
            if self.shapes else np.zeros(0)

    def routed(self, outputs: Mapping[str, np.ndarray]) -> tuple[str, np.ndarray | None, np.ndarray | None] | None:
        """(task, velocity, acceleration) to add to a task's references (None: the sensor routes nothing)."""
        if not self.route:
            return None
        v, a = self.route.get("velocity"), self.route.get("acceleration")
        return (self.route["task"], None if v is None else outputs[v].reshape(-1),
                None if a is None else outputs[a].reshape(-1))
