"""What the figures need besides the log: a small, plain :class:`FigureContext`, and one-pass column access.

Every figure function takes plain data, a :class:`~uvms.sim.trajectory.Trajectory` and a
:class:`FigureContext`, so figures can be redrawn from a run folder without rerunning the simulation
(:func:`load_run_folder`). A :class:`~uvms.scenarios.docking.DockingRun` is accepted as well; its context is
built by :meth:`FigureContext.from_run`.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from uvms.sim.trajectory import Trajectory

if TYPE_CHECKING:  # pragma: no cover
    from uvms.model.vehicle import VehicleModel
    from uvms.scenarios.docking import DockingRun, DockingSetup


def _array(x, shape: tuple[int, ...] | None = None) -> np.ndarray:
    a = np.array(x, dtype=float)
    if shape is not None and a.shape != shape:
        raise ValueError(f"expected shape {shape}, got {a.shape}")
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class FigureContext:
    """The constants of a docking run that its figures draw (everything in SI units, inertial NED frame).

    ``p_star`` (2N,) desired normalized features [x1, y1, ...]; camera intrinsics in pixels;
    ``obstacle_radius_m`` (d_r), ``d_min_m`` and ``obstacle_center_m`` are ``None`` when the obstacle is
    disabled; ``thrust_limits_N`` (7,), ``joint_torque_limits_Nm`` (8,), ``theta_C_rad`` (8,) the joint
    reference; ``plant`` the vehicle model for link poses (``None``: the 3-D view draws paths only);
    ``link_lengths_m`` (n_bodies,); ``markers_world_m`` (N, 3), ``station_position_m`` (3,) and
    ``station_rotation`` (3, 3) R_world_station; ``marker_side_m``; ``docked_camera_position_m`` (3,);
    ``docking_feature_error`` the docking criterion on ‖p − p*‖; ``status`` and ``reason`` of the run;
    ``name`` of the scenario.
    """

    p_star: np.ndarray
    fx_px: float = 500.0
    fy_px: float = 500.0
    cx_px: float = 320.0
    cy_px: float = 240.0
    width_px: int = 640
    height_px: int = 480
    obstacle_radius_m: float | None = None
    d_min_m: float | None = None
    obstacle_center_m: np.ndarray | None = None
    thrust_limits_N: np.ndarray = field(default_factory=lambda: _array(np.full(7, 60.0)))
    joint_torque_limits_Nm: np.ndarray = field(default_factory=lambda: _array(np.full(8, 20.0)))
    theta_C_rad: np.ndarray | None = None
    plant: VehicleModel | None = None
    link_lengths_m: np.ndarray | None = None
    markers_world_m: np.ndarray | None = None
    station_position_m: np.ndarray | None = None
    station_rotation: np.ndarray | None = None
    marker_side_m: float | None = None
    docked_camera_position_m: np.ndarray | None = None
    docking_feature_error: float | None = None
    status: str = "ok"
    reason: str = ""
    name: str = "docking"

    def __post_init__(self):
        for key in ("p_star", "obstacle_center_m", "thrust_limits_N", "joint_torque_limits_Nm", "theta_C_rad",
                    "link_lengths_m", "markers_world_m", "station_position_m", "station_rotation",
                    "docked_camera_position_m"):
            value = getattr(self, key)
            if value is not None:
                object.__setattr__(self, key, _array(value))
        if self.p_star.ndim != 1 or len(self.p_star) % 2:
            raise ValueError(f"p_star must be (2N,) normalized features, got shape {self.p_star.shape}")
        if self.obstacle_center_m is not None and self.obstacle_center_m.shape != (3,):
            raise ValueError(f"obstacle_center_m must be (3,), got {self.obstacle_center_m.shape}")
        if self.markers_world_m is not None and self.markers_world_m.shape[-1] != 3:
            raise ValueError(f"markers_world_m must be (N, 3), got {self.markers_world_m.shape}")

    # --- derived -------------------------------------------------------------------------------------------
    @property
    def obstacle_enabled(self) -> bool:
        return self.obstacle_radius_m is not None and self.obstacle_center_m is not None

    @property
    def n_markers(self) -> int:
        return len(self.p_star) // 2

    def to_pixels(self, normalized: np.ndarray) -> np.ndarray:
        """(u, v) = (f_x x + c_x, f_y y + c_y) of normalized coordinates (..., 2) [px]."""
        xy = np.asarray(normalized, dtype=float)
        return np.stack([self.fx_px * xy[..., 0] + self.cx_px, self.fy_px * xy[..., 1] + self.cy_px], axis=-1)

    @property
    def p_star_px(self) -> np.ndarray:
        """Desired features in pixels, (N, 2)."""
        return self.to_pixels(self.p_star.reshape(-1, 2))

    # --- construction --------------------------------------------------------------------------------------
    @classmethod
    def from_setup(cls, setup: DockingSetup, *, status: str = "ok", reason: str = "") -> FigureContext:
        """The context of a built scenario (:func:`uvms.scenarios.build_docking`)."""
        cfg, plant, cam, station = setup.config, setup.plant, setup.camera, setup.station
        obstacle = setup.obstacle
        return cls(
            p_star=setup.p_star,
            fx_px=cam.fx_px, fy_px=cam.fy_px, cx_px=cam.cx_px, cy_px=cam.cy_px,
            width_px=int(cam.width_px), height_px=int(cam.height_px),
            obstacle_radius_m=float(obstacle.radius_m) if obstacle is not None else None,
            d_min_m=float(setup.d_min_m) if (obstacle is not None and setup.d_min_m is not None) else None,
            obstacle_center_m=np.asarray(obstacle.center_m, dtype=float) if obstacle is not None else None,
            thrust_limits_N=plant.thrust_limits_N,
            joint_torque_limits_Nm=plant.joint_torque_limits_Nm,
            theta_C_rad=setup.theta_C,
            plant=plant,
            link_lengths_m=np.array([link.length_m for link in plant.description.links]),
            markers_world_m=station.markers_world(),
            station_position_m=station.position_m,
            station_rotation=station.rotation,
            marker_side_m=float(cfg.dock.marker_side_m),
            docked_camera_position_m=setup.T_world_camera_docked[:3, 3],
            docking_feature_error=float(cfg.docking.feature_error),
            status=status, reason=reason, name=cfg.name,
        )

    @classmethod
    def from_run(cls, run: DockingRun) -> FigureContext:
        """The context of a simulated run (``run.setup`` holds the plant, camera, station and obstacle)."""
        return cls.from_setup(run.setup, status=run.status, reason=run.reason)


def load_run_folder(path: str | Path) -> tuple[Trajectory, FigureContext]:
    """The log and figure context of a run folder (``trajectory.csv``, ``config.resolved.toml``,
    ``summary.json``).

    The scenario is rebuilt from the resolved config with the logged ``d_min_m`` (d_min is not re-estimated).
    """
    from uvms.scenarios import build_docking, load_scenario

    folder = Path(path)
    traj = Trajectory.from_csv(folder / "trajectory.csv")
    summary: dict[str, Any] = {}
    if (folder / "summary.json").exists():
        summary = json.loads((folder / "summary.json").read_text())
    overrides = []
    d_min = summary.get("d_min_m")
    if isinstance(d_min, (int, float)) and math.isfinite(d_min):
        overrides.append(f"obstacle.d_min_m={float(d_min)!r}")
    setup = build_docking(load_scenario(folder / "config.resolved.toml", overrides=overrides))
    return traj, FigureContext.from_setup(setup, status=str(summary.get("status", "ok")),
                                          reason=str(summary.get("reason", "")))


class Log:
    """Column access on one copy of a trajectory's data (``Trajectory[...]`` stacks the rows on every call).

    ``log["t_s"]``; ``log.get(name)`` gives NaNs for a missing column; ``log.group("thrust")`` (n_samples, k).
    """

    def __init__(self, traj: Trajectory):
        self.columns = tuple(traj.columns)
        self._index = {c: i for i, c in enumerate(self.columns)}
        self.data = traj.array()
        self.n = self.data.shape[0]

    def __len__(self) -> int:
        return self.n

    def __contains__(self, column: str) -> bool:
        return column in self._index

    def __getitem__(self, column: str) -> np.ndarray:
        return self.data[:, self._index[column]]

    def get(self, column: str) -> np.ndarray:
        return self[column] if column in self._index else np.full(self.n, np.nan)

    def group_names(self, prefix: str) -> list[str]:
        """Numbered columns ``prefix_1...`` in numeric order (``theta`` does not match ``theta_dot_1``)."""
        found = []
        for c in self.columns:
            rest = c[len(prefix) + 1:] if c.startswith(prefix + "_") else ""
            head = rest.split("_")[0]
            if head.isdigit():
                found.append((int(head), c))
        return [c for _, c in sorted(found)]

    def group(self, prefix: str) -> np.ndarray:
        cols = self.group_names(prefix)
        return self.data[:, [self._index[c] for c in cols]] if cols else np.zeros((self.n, 0))

    @property
    def t(self) -> np.ndarray:
        return self.get("t_s")

    def features_px(self, ctx: FigureContext) -> np.ndarray:
        """Logged marker features in pixels, (n_samples, N, 2)."""
        u = self.group("feature_u")
        v = self.group("feature_v")
        return ctx.to_pixels(np.stack([u, v], axis=-1))

    def configurations(self) -> np.ndarray:
        """q = [p, quaternion (w first), θ] of every sample, (n_samples, 7 + n)."""
        base = [self.get(c) for c in ("base_x_m", "base_y_m", "base_z_m", "base_qw", "base_qx", "base_qy",
                                      "base_qz")]
        return np.column_stack(base + [self.group("theta")])


def resolve(data, ctx: FigureContext | None) -> tuple[Log, FigureContext]:
    """(Log, FigureContext) from a DockingRun, or from a Trajectory (or Log) with its context."""
    if isinstance(data, Log):
        log = data
    elif isinstance(data, Trajectory):
        log = Log(data)
    elif hasattr(data, "trajectory") and hasattr(data, "setup"):
        log = Log(data.trajectory)
        if ctx is None:
            ctx = FigureContext.from_run(data)
    else:
        raise TypeError(f"expected a DockingRun or a Trajectory, got {type(data).__name__}")
    if ctx is None:
        raise TypeError("a Trajectory needs its FigureContext: pass ctx=FigureContext.from_run(run) "
                        "or use uvms.viz.load_run_folder(path)")
    return log, ctx
