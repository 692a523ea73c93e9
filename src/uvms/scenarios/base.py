"""What every scenario kind provides, and the registry that finds a kind by the ``kind`` key of its file.

A scenario is a TOML file plus a small Python class: the class validates the file (its pydantic ``Config``),
builds the parts of the closed loop (:class:`uvms.sim.engine.Simulation`), and says what a run of it means
(:meth:`Scenario.summarize`) and what its figures draw (:meth:`Scenario.scene`). The loop itself is the engine's.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from importlib import resources
from pathlib import Path
from typing import ClassVar

from uvms.configfile import read_toml, validate
from uvms.errors import ConfigError
from uvms.scenarios.config import apply_overrides
from uvms.sim import engine
from uvms.sim.engine import Run, Simulation


class Scenario(ABC):
    """A scenario kind. Subclasses set the class attributes and build their parts in ``__init__(config)``."""

    kind: ClassVar[str]
    config_class: ClassVar[type]
    summary_line: ClassVar[str]  # one line for ``uvms scenarios``
    packaged_file: ClassVar[str]  # its file in uvms/scenarios/data
    figures: ClassVar[tuple[str, ...]]  # the figures of uvms.viz.FIGURES its run folder gets (and, on request,
    # the static 3-D view trajectory_3d: the replay page is the 3-D view of every run)
    summary_fields: ClassVar[tuple[str, ...]]  # the scalar fields of its summary that a sweep's rows keep

    def __init__(self, config):
        self.config = config

    @abstractmethod
    def simulation(self, controller=None, sensors=()) -> Simulation:
        """The closed loop of this scenario, ready to run from its initial state; ``controller`` and ``sensors``
        (objects of the plug-in protocols of :mod:`uvms.sim.plugins`) in place of its controller and beside its
        sensors."""

    @abstractmethod
    def summarize(self, run: Run) -> dict:
        """The fields of ``summary.json`` for a run of this scenario."""

    @abstractmethod
    def scene(self) -> dict:
        """What the figures draw besides the log (``scene.json``: plain JSON data, see uvms.viz.FigureContext)."""

    @property
    def duration_s(self) -> float:
        return self.config.simulation.duration_s


SCENARIOS: dict[str, type[Scenario]] = {}


def register(cls: type[Scenario]) -> type[Scenario]:
    """Class decorator: make a scenario kind known to ``uvms run``, ``uvms scenarios`` and sweeps."""
    SCENARIOS[cls.kind] = cls
    return cls


def scenario_class(kind: str) -> type[Scenario]:
    if kind not in SCENARIOS:
        raise ConfigError("kind", f"unknown scenario kind {kind!r}", f"one of {sorted(SCENARIOS)}")
    return SCENARIOS[kind]


def packaged_path(name: str) -> Path:
    return Path(str(resources.files("uvms.scenarios") / "data" / name))


def kind_of(data: dict) -> str:
    """The ``kind`` of a scenario file's data; a file without one is a docking scenario (as before kinds)."""
    kind = data.get("kind", "docking")
    if not isinstance(kind, str):
        raise ConfigError("kind", f"got {kind!r}", f"a string, one of {sorted(SCENARIOS)}")
    return kind


def config_from_dict(data: dict, overrides: list[str] | None = None, base_dir: str | Path | None = None):
    """The validated config of a scenario file's data, with ``KEY=VALUE`` overrides applied (``kind`` may be
    overridden too). The files of the user's parts (``controller.plugin``, ``sensors[i].plugin``) are found
    relative to ``base_dir`` (the scenario file's folder), else to the working directory, and recorded with their
    absolute paths (a sweep's workers import the same file)."""
    data = resolve_plugins(apply_overrides(data, overrides), base_dir)
    return validate(scenario_class(kind_of(data)).config_class, data)


def resolve_plugins(data: dict, base_dir: str | Path | None) -> dict:
    """``data`` with the file paths of its plug-in specs made absolute (:func:`uvms.sim.plugins.resolve_spec`)."""
    from uvms.sim.plugins import resolve_spec

    controller = data.get("controller")
    if isinstance(controller, dict) and isinstance(controller.get("plugin"), str):
        controller = dict(controller, plugin=resolve_spec(controller["plugin"], base_dir, "controller.plugin"))
        data = dict(data, controller=controller)
    sensors = data.get("sensors")
    if isinstance(sensors, list):
        resolved = []
        for i, sensor in enumerate(sensors):
            if isinstance(sensor, dict) and isinstance(sensor.get("plugin"), str):
                sensor = dict(sensor, plugin=resolve_spec(sensor["plugin"], base_dir, f"sensors[{i}].plugin"))
            resolved.append(sensor)
        data = dict(data, sensors=resolved)
    return data


def scenario_path(name_or_path: str | Path) -> Path:
    """A packaged scenario by name (``"station-keeping"``, with or without ``.toml``) or a scenario file."""
    text = str(name_or_path)
    packaged = packaged_path(text if text.endswith(".toml") else f"{text}.toml")
    if "/" not in text and packaged.is_file() and not Path(text).is_file():
        return packaged
    return Path(text)


def read_scenario(path: str | Path | None = None) -> dict:
    """The data of a scenario file (default: the packaged docking scenario), its plug-ins' files found relative
    to its folder."""
    path = scenario_path(path) if path is not None else packaged_path("docking.toml")
    return resolve_plugins(read_toml(path), Path(path).resolve().parent)


def load_config(path: str | Path | None = None, overrides: list[str] | None = None):
    """The config of a scenario file or a packaged scenario's name (default: the packaged docking scenario), of
    whatever kind it names."""
    path = scenario_path(path) if path is not None else packaged_path("docking.toml")
    return config_from_dict(read_toml(path), overrides, Path(path).resolve().parent)


def build(config) -> Scenario:
    """The scenario object of a validated config (its parts built; ConfigError on what only building finds)."""
    return scenario_class(config.kind)(config)


def scenario_loop(scenario, *, controller=None, sensors=(), overrides=None) -> Simulation:
    """The closed loop of a scenario: a packaged name (``"station-keeping"``), a scenario file, or a config, with
    ``controller`` and ``sensors`` (objects of the plug-in protocols of :mod:`uvms.sim.plugins`) in place of the
    scenario's controller and beside its sensors (:meth:`uvms.sim.engine.Simulation.from_scenario`)."""
    config = scenario
    if isinstance(scenario, str | Path):
        config = load_config(scenario, list(overrides or ()))
    elif overrides:
        raise ValueError("pass overrides with a scenario name or file; apply them to a config yourself")
    return build(config).simulation(controller=controller, sensors=sensors)


engine.SCENARIO_LOOP = scenario_loop
