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
    def simulation(self) -> Simulation:
        """The closed loop of this scenario, ready to run from its initial state."""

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


def config_from_dict(data: dict, overrides: list[str] | None = None):
    """The validated config of a scenario file's data, with ``KEY=VALUE`` overrides applied (``kind`` may be
    overridden too)."""
    data = apply_overrides(data, overrides)
    return validate(scenario_class(kind_of(data)).config_class, data)


def load_config(path: str | Path | None = None, overrides: list[str] | None = None):
    """The config of a scenario file (default: the packaged docking scenario), of whatever kind it names."""
    return config_from_dict(read_toml(path if path is not None else packaged_path("docking.toml")), overrides)


def build(config) -> Scenario:
    """The scenario object of a validated config (its parts built; ConfigError on what only building finds)."""
    return scenario_class(config.kind)(config)
