"""A run folder as the exporters read it: the log, the scene, the vehicle and the camera's frames, without
rebuilding the scenario (as :mod:`uvms.viz` does: nothing here imports a scenario).

* ``trajectory.csv``: one row per control period, named columns with their units (:mod:`uvms.sim.channels`);
* ``scene.json``: what the figures draw (environment bodies, the station, the camera's intrinsics, p*, ...);
* ``config.resolved.toml``: ``[vehicle] name``, a packaged vehicle or a file (a relative path is tried from the
  current folder, then from the run folder); ``scene.json``'s ``vehicle`` when the config is missing;
* ``camera/frames.csv`` (``t_s,file``) with the images it names (under ``camera/``), when a rendered camera ran.

Every problem with the folder is a :class:`~uvms.errors.ConfigError` on ``RUN_DIR`` (an input error).
"""

from __future__ import annotations

import csv
import itertools
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uvms.configfile import read_toml
from uvms.errors import ConfigError
from uvms.model.vehicle import VehicleModel, load_vehicle
from uvms.sim.trajectory import Trajectory

FIELD = "RUN_DIR"
ALLOWED = "a run folder written by uvms run or uvms dock"
CAMERA_FRAMES = Path("camera") / "frames.csv"


@dataclass(frozen=True)
class CameraFrame:
    """One image of the rendered camera: its time and file."""

    t_s: float
    path: Path


@dataclass(frozen=True, eq=False)
class RunFolder:
    """The parts of a run folder the exporters use. ``data`` (n_rows, n_columns) is the whole log."""

    path: Path
    columns: tuple[str, ...]
    data: np.ndarray
    scene: dict
    vehicle_name: str
    camera_frames: tuple[CameraFrame, ...] = ()

    @classmethod
    def read(cls, path: str | Path) -> RunFolder:
        folder = Path(path)
        if not folder.is_dir():
            raise ConfigError(FIELD, f"{folder} is not a folder", ALLOWED)
        for name in ("trajectory.csv", "scene.json"):
            if not (folder / name).is_file():
                raise ConfigError(FIELD, f"{folder} holds no {name}", ALLOWED)
        try:
            traj = Trajectory.from_csv(folder / "trajectory.csv")
            scene = json.loads((folder / "scene.json").read_text())
        except (OSError, ValueError, StopIteration) as exc:
            raise ConfigError(FIELD, f"{folder}: cannot read its log or scene ({exc})", ALLOWED) from None
        data = traj.array().reshape(len(traj), len(traj.columns))
        run = cls(folder, tuple(traj.columns), data, scene, _vehicle_name(folder, scene), _camera_frames(folder))
        run._check_time()
        return run

    # --- columns ------------------------------------------------------------------------------------------------
    def __contains__(self, column: str) -> bool:
        return column in self.columns

    @property
    def n_rows(self) -> int:
        return self.data.shape[0]

    def column(self, name: str) -> np.ndarray:
        return self.data[:, self.columns.index(name)]

    def numbered(self, prefix: str, suffix: str = "") -> list[str]:
        """Columns ``prefix_1suffix``, ``prefix_2suffix``, ... in numeric order (``theta`` with suffix ``_rad``
        does not match ``theta_dot_1_rad_s``)."""
        found = []
        for c in self.columns:
            if c.startswith(prefix + "_") and c.endswith(suffix):
                head = c[len(prefix) + 1:len(c) - len(suffix)]
                if head.isdigit():
                    found.append((int(head), c))
        return [c for _, c in sorted(found)]

    def block(self, names: list[str]) -> np.ndarray:
        """(n_rows, len(names)) of those columns."""
        return self.data[:, [self.columns.index(c) for c in names]] if names else np.zeros((self.n_rows, 0))

    def configurations(self) -> np.ndarray:
        """q = [p, quaternion (w first), θ] of every row, (n_rows, 7 + n) (:mod:`uvms.conventions`)."""
        base = ["base_x_m", "base_y_m", "base_z_m", "base_qw", "base_qx", "base_qy", "base_qz"]
        missing = [c for c in base if c not in self]
        if missing:
            raise ConfigError(FIELD, f"{self.path / 'trajectory.csv'} has no column {missing[0]}", ALLOWED)
        return self.block(base + self.numbered("theta", "_rad"))

    def vehicle(self) -> VehicleModel:
        """The run's vehicle (kinematics and names are what the exporters need)."""
        return load_vehicle(self.vehicle_name)

    def _check_time(self) -> None:
        if "t_s" not in self:
            raise ConfigError(FIELD, f"{self.path / 'trajectory.csv'} has no column t_s", ALLOWED)
        t = self.column("t_s")
        if not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0.0):
            raise ConfigError(FIELD, f"{self.path / 'trajectory.csv'}: t_s is not finite and non-decreasing", ALLOWED)


def _vehicle_name(folder: Path, scene: dict) -> str:
    name = None
    config = folder / "config.resolved.toml"
    if config.is_file():
        name = (read_toml(config).get("vehicle") or {}).get("name")
    name = name or scene.get("vehicle")
    if not name:
        raise ConfigError(FIELD, f"{folder}: neither config.resolved.toml nor scene.json names the vehicle", ALLOWED)
    if not Path(name).is_absolute() and not Path(name).exists() and (folder / name).exists():
        return str(folder / name)
    return str(name)


def _camera_frames(folder: Path) -> tuple[CameraFrame, ...]:
    index = folder / CAMERA_FRAMES
    if not index.is_file():
        return ()
    frames = []
    with open(index, newline="") as f:
        for line, row in enumerate(csv.DictReader(f), start=2):
            try:
                t_s = float(row["t_s"])
                name = row["file"]
            except (KeyError, TypeError, ValueError):
                raise ConfigError(FIELD, f"{index}:{line}: expected columns t_s,file", ALLOWED) from None
            path = next((p for p in (index.parent / name, folder / name) if p.is_file()), None)
            if path is None or not math.isfinite(t_s):
                raise ConfigError(FIELD, f"{index}:{line}: no image {name!r} at t_s = {t_s}", ALLOWED)
            frames.append(CameraFrame(t_s, path))
    if any(b.t_s < a.t_s for a, b in itertools.pairwise(frames)):
        raise ConfigError(FIELD, f"{index}: t_s goes backwards", ALLOWED)
    return tuple(frames)
