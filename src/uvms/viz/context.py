"""What the figures need besides the log: a small, plain :class:`FigureContext`, and one-pass column access.

Every figure function takes plain data, a :class:`~uvms.sim.trajectory.Trajectory` and a
:class:`FigureContext`, so figures can be redrawn from a run folder without rerunning the simulation
(:func:`load_run_folder`). A :class:`~uvms.sim.engine.Run` is accepted as well; its context comes from the
scene description its scenario attached (``run.scene``, the same data as a run folder's ``scene.json``), so this
package never rebuilds a scenario. A log longer than :data:`MAX_PLOT_ROWS` is drawn from evenly spaced rows.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from uvms.model.vehicle import VehicleModel, load_vehicle
from uvms.sim.engine import Run
from uvms.sim.trajectory import Trajectory

MAX_PLOT_ROWS = 200_000
"""Rows a figure draws at most: a longer log (a long run's) is sampled at evenly spaced rows, first and last
included, so its figures draw quickly and in bounded memory. A peak between two samples is not drawn; the summary's
maxima are taken over every row."""


def evenly_spaced_rows(n_rows: int, count: int) -> np.ndarray:
    """Indices of ``count`` rows (at most ``n_rows``) evenly spaced over ``n_rows``, first and last included."""
    if n_rows <= 0:
        return np.zeros(0, dtype=int)
    count = max(1, min(int(count), n_rows))
    return np.unique(np.linspace(0, n_rows - 1, count).round().astype(int))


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
    ``name`` of the scenario; ``title`` of the 3-D view and ``camera_target_label`` of its camera target;
    ``bodies`` the environment bodies of ``scene["bodies"]`` (dicts, see :mod:`uvms.viz.replay`); ``set_tasks``
    the set tasks of ``scene["set_tasks"]`` (dicts: ``name``, ``d_min_m``, ``distance`` "base" or "hull").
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
    title: str = "Docking manoeuvre"  # of the 3-D view
    camera_target_label: str = "docked camera"  # what docked_camera_position_m marks
    insertion: dict | None = None  # an insertion's funnel, probe, K_c δ and phase times (uvms.viz.insertion)
    bodies: tuple = ()
    set_tasks: tuple = ()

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
    def hull_tasks(self) -> tuple:
        """The set tasks on hull distances (``obstacle.distance = "hull"``), empty for the paper's base task."""
        return tuple(t for t in self.set_tasks if t.get("distance") == "hull")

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
    def from_scene(cls, scene: dict, *, status: str = "ok", reason: str = "",
                   plant: VehicleModel | None = None) -> FigureContext:
        """The context of a scene description (``scene.json`` of a run folder, ``run.scene``): plain JSON data
        with the keys of this class (``camera`` holds the intrinsics, ``obstacle`` the centre, d_r and d_min,
        ``vehicle`` the vehicle to draw, loaded by name unless ``plant`` is given). Missing keys stay unset."""
        camera = scene.get("camera") or {}
        obstacle = scene.get("obstacle") or {}
        vehicle = scene.get("vehicle")
        keys = ("thrust_limits_N", "joint_torque_limits_Nm", "theta_C_rad", "link_lengths_m", "markers_world_m",
                "station_position_m", "station_rotation", "marker_side_m", "docked_camera_position_m",
                "docking_feature_error", "title", "camera_target_label", "insertion")
        return cls(
            p_star=np.array(scene.get("p_star", []), dtype=float),
            **{k: camera[k] for k in ("fx_px", "fy_px", "cx_px", "cy_px", "width_px", "height_px") if k in camera},
            obstacle_radius_m=obstacle.get("radius_m"), d_min_m=obstacle.get("d_min_m"),
            obstacle_center_m=obstacle.get("center_m"),
            plant=plant if plant is not None else load_vehicle(vehicle) if vehicle else None,
            bodies=tuple(dict(b) for b in scene.get("bodies") or ()),
            set_tasks=tuple(dict(t) for t in scene.get("set_tasks") or ()),
            **{k: scene[k] for k in keys if scene.get(k) is not None},
            status=status, reason=reason, name=scene.get("name", ""),
        )

    @classmethod
    def from_run(cls, run: Run) -> FigureContext:
        """The context of a simulated run (its scenario attached ``run.scene``; the vehicle drawn is the
        scenario's plant, when it has one)."""
        if run.scene is None:
            raise TypeError("this run carries no scene description (run.scene): build it through a scenario")
        plant = getattr(run.scenario, "plant", None)
        return cls.from_scene(run.scene, status=run.status, reason=run.reason,
                              plant=plant if isinstance(plant, VehicleModel) else None)


def load_run_folder(path: str | Path) -> tuple[Trajectory, FigureContext]:
    """The log and figure context of a run folder (``trajectory.csv``, ``scene.json``, ``summary.json``)."""
    folder = Path(path)
    traj = Trajectory.from_csv(folder / "trajectory.csv")
    summary: dict[str, Any] = {}
    if (folder / "summary.json").exists():
        summary = json.loads((folder / "summary.json").read_text())
    if not (folder / "scene.json").exists():
        raise FileNotFoundError(f"{folder / 'scene.json'}: not a run folder of this uvms version (no scene.json)")
    scene = json.loads((folder / "scene.json").read_text())
    return traj, FigureContext.from_scene(scene, status=str(summary.get("status", "ok")),
                                          reason=str(summary.get("reason", "")))


class Log:
    """Column access on the rows of a trajectory that the figures draw: all of them, or, beyond ``max_rows``,
    evenly spaced ones (:func:`evenly_spaced_rows`), read block by block into one array (``max_rows``: default
    :data:`MAX_PLOT_ROWS`).

    ``log["t_s"]``; ``log.get(name)`` gives NaNs for a missing column; ``log.group("thrust")`` (n_samples, k);
    ``n_logged`` is the number of rows of the trajectory, ``n`` (``len``) that of the rows drawn.
    """

    def __init__(self, traj: Trajectory, max_rows: int | None = None):
        max_rows = MAX_PLOT_ROWS if max_rows is None else max_rows
        self.columns = tuple(traj.columns)
        self._index = {c: i for i, c in enumerate(self.columns)}
        self.n_logged = len(traj)
        if self.n_logged <= max_rows:
            self.data = traj.array()
        else:
            self.data = traj.take(evenly_spaced_rows(self.n_logged, max_rows))
        self.n = self.data.shape[0]

    @classmethod
    def of_array(cls, columns, data: np.ndarray, n_logged: int | None = None) -> Log:
        """The Log of rows already read: ``data`` (n, len(columns)), drawn from a trajectory of ``n_logged``
        rows (default n). For a process that gets the rows from another (:mod:`uvms.viz.workers`)."""
        log = cls.__new__(cls)
        log.columns = tuple(columns)
        log._index = {c: i for i, c in enumerate(log.columns)}
        log.data = np.asarray(data, dtype=float).reshape(-1, len(log.columns))
        log.n = log.data.shape[0]
        log.n_logged = log.n if n_logged is None else int(n_logged)
        return log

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
    """(Log, FigureContext) from a Run, or from a Trajectory (or Log) with its context."""
    if isinstance(data, Log):
        log = data
    elif isinstance(data, Trajectory):
        log = Log(data)
    elif isinstance(data, Run):
        log = Log(data.trajectory)
        if ctx is None:
            ctx = FigureContext.from_run(data)
    else:
        raise TypeError(f"expected a Run or a Trajectory, got {type(data).__name__}")
    if ctx is None:
        raise TypeError("a Trajectory needs its FigureContext: pass ctx=FigureContext.from_run(run) "
                        "or use uvms.viz.load_run_folder(path)")
    return log, ctx
