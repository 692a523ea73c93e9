"""The replay page of a run, ``replay.html``: one self-contained HTML file that plays the run in a browser.

The page holds everything it shows: meshcat's three.js viewer (``web/meshcat.min.js``, inlined), the page's own
script and style (``web/replay.js``, ``web/replay.css``) and the run's data, so it needs no network, no server and
no other file, and a run folder opened years later still replays. On a timeline that the user plays, pauses and
scrubs it shows, in 3-D (inertial NED, drawn z up): the vehicle's collision hull (one capsule a link and the extra
shapes), the camera, the station face with its markers, the docked (or held) camera position, the environment
bodies, the base and camera paths, and contact-force arrows; beside it, the camera's image plane with the features
p and their desired positions p* (over the rendered camera's saved frame nearest the cursor, when the run saved
frames), the set tasks and whether each is active, and the key time series with a cursor.

The data are frames of the log, evenly spaced rows at about ``fps`` per second of simulated time (at most
``max_frames``), stored as little-endian float32 arrays in base64. :func:`read_replay` decodes them again; a test
checks that they agree with ``trajectory.csv`` within float32 rounding.

What the page draws besides the log comes from the figure context (``scene.json``), and two optional hooks let
later parts of the simulator show more without changing the page:

* **Environment bodies**: ``scene["bodies"]``, a list of ``{"name", "shape", "position_m", "rotation", ...}`` with
  the shape's parameters as in :mod:`uvms.model.shapes` (``sphere``: ``radius_m``; ``capsule``: ``radius_m``,
  ``half_length_m``; ``box``: ``half_extents_m``; ``plane``: none, solid below its xy plane, e.g. a seabed;
  ``cone``: ``seat_radius_m``, ``mouth_radius_m``, ``depth_m``, a receptacle funnel about its x axis), placed at
  ``rotation`` = R_world_shape (default identity), ``position_m`` = p_world_shape, as the scenarios' ``scene()``
  write them. The body named ``obstacle`` gets the translucent d_min sphere of ``scene["obstacle"]``; a scene
  without bodies but with ``scene["obstacle"]`` (an older run folder) gets that sphere of radius d_r.
* **Contact**: columns ``<body>_contact_force_N`` (the magnitude of the body's contact force on the hull) and
  ``<body>_clearance_m`` (the hull's distance to it) are plotted, and a body whose force is not zero is lit in the
  view; columns ``<body>_contact_fx_N``, ``_fy_N``, ``_fz_N`` (the force on the vehicle, world NED) with
  ``<body>_contact_x_m``, ``_y_m``, ``_z_m`` (its point of application) are drawn as an arrow. Without such
  columns, nothing.

The page answers ``?t=SECONDS`` (start there) and ``?play=1`` (start playing), and exposes ``window.uvmsReplay``
(``setTime(t)``, ``state()``) for scripted use and the browser test.
"""

from __future__ import annotations

import base64
import html
import json
import math
import re
from importlib import resources
from pathlib import Path

import numpy as np

from uvms.atomic import write_bytes_atomic
from uvms.sim.engine import Run
from uvms.sim.runfolder import jsonable
from uvms.sim.trajectory import Trajectory
from uvms.viz import colors as C
from uvms.viz.context import FigureContext, Log, evenly_spaced_rows, resolve

REPLAY_NAME = "replay.html"
FORMAT_VERSION = 1
FPS = 30.0
"""Frames per second of simulated time that the page stores (the log has 100 a second by default)."""
MAX_FRAMES = 5400
"""Frames at most (3 min at 30 fps, about 2 MB of data): a longer run is stored at a lower rate."""
MAX_CAMERA_IMAGES = 60
"""A rendered camera's saved frames shown at most (evenly chosen; some 50–150 kB of PNG each)."""

_DATA_ID = "uvms-data"
_DATA_RE = re.compile(r'<script type="application/json" id="uvms-data">(.*?)</script>', re.DOTALL)
_CONTACT_VECTOR_RE = re.compile(r"^(.+)_contact_fx_N$")
_CONTACT_MAGNITUDE_RE = re.compile(r"^(.+)_contact_force_N$")
_CLEARANCE_RE = re.compile(r"^(.+)_clearance_m$")


# --- the data ---------------------------------------------------------------------------------------------------
def frame_rows(n_rows: int, t_first_s: float, t_last_s: float, fps: float = FPS,
               max_frames: int = MAX_FRAMES) -> np.ndarray:
    """The rows of the page's frames among ``n_rows`` rows logged from ``t_first_s`` to ``t_last_s``: evenly
    spaced, first and last included, about ``fps`` a second of simulated time, at most ``max_frames``."""
    if n_rows <= 0:
        return np.zeros(0, dtype=int)
    span = t_last_s - t_first_s if math.isfinite(t_first_s) and math.isfinite(t_last_s) else 0.0
    return evenly_spaced_rows(n_rows, min(int(max_frames), math.floor(max(span, 0.0) * fps) + 1))


def _frames(data, ctx: FigureContext | None, fps: float, max_frames: int) -> tuple[Log, np.ndarray, FigureContext]:
    """(the frames as a Log of those rows only, their row numbers, the context): from a Run or a Trajectory, only
    the frames' rows are read (memory bounded by ``max_frames``, whatever the length of the log); their numbers are
    those of ``trajectory.csv``."""
    traj = data.trajectory if isinstance(data, Run) else data
    if not isinstance(traj, Trajectory):
        log, ctx = resolve(data, ctx)
        rows = frame_rows(len(log), *(log.t[[0, -1]] if len(log) else (0.0, 0.0)), fps, max_frames)
        return Log.of_array(log.columns, log.data[rows], log.n_logged), rows, ctx
    if ctx is None and isinstance(data, Run):
        ctx = FigureContext.from_run(data)
    if ctx is None:
        raise TypeError("a Trajectory needs its FigureContext: pass ctx=FigureContext.from_run(run) "
                        "or use uvms.viz.load_run_folder(path)")
    n = len(traj)
    ends = traj.take(np.array([0, n - 1]))[:, traj.index("t_s")] if n else (0.0, 0.0)
    rows = frame_rows(n, float(ends[0]), float(ends[-1]), fps, max_frames)
    frames = traj.take(rows) if n else np.zeros((0, len(traj.columns)))
    return Log.of_array(traj.columns, frames, n), rows, ctx


def replay_data(data, ctx: FigureContext | None = None, *, fps: float = FPS, max_frames: int = MAX_FRAMES,
                camera_images=None) -> dict:
    """The page's data, JSON-ready: the scene, the vehicle, the time series to plot, ``arrays``, {name:
    ``{"dtype", "shape", "data"}``} with the frames (base64 of little-endian float32, ``row`` uint32: the row of
    ``trajectory.csv``), and ``camera_images``, a rendered camera's saved frames [{"t_s", "src"}] (PNG data URLs,
    at most :data:`MAX_CAMERA_IMAGES`), which the image plane shows nearest the cursor.

    ``data``: a :class:`~uvms.sim.engine.Run` (its ``camera_frames`` are the images), or a Trajectory with
    ``ctx`` (e.g. from :func:`uvms.viz.load_run_folder`); ``camera_images`` [(t_s, PNG bytes)] in place of the
    run's.
    """
    log, rows, ctx = _frames(data, ctx, fps, max_frames)
    frames = log.data
    index = {c: i for i, c in enumerate(log.columns)}

    def col(name: str) -> np.ndarray:
        return frames[:, index[name]] if name in index else np.full(len(rows), np.nan)

    def group(prefix: str) -> np.ndarray:
        names = log.group_names(prefix)
        return frames[:, [index[c] for c in names]] if names else np.zeros((len(rows), 0))

    arrays: dict[str, np.ndarray] = {
        "row": rows.astype(np.uint32),
        "t_s": col("t_s"),
        "base_m": np.column_stack([col(f"base_{a}_m") for a in "xyz"]),
    }
    if "camera_x_m" in index:
        arrays["camera_m"] = np.column_stack([col(f"camera_{a}_m") for a in "xyz"])
    n_features = len(log.group_names("feature_u"))
    if n_features:
        arrays["features"] = np.stack([group("feature_u"), group("feature_v")], axis=-1)  # (n, N, 2) normalized
    vehicle = _vehicle(ctx)
    poses = _link_poses(log, ctx, frames, index) if vehicle is not None else None
    if poses is not None:
        arrays["link_pose"] = poses
    tasks = _set_tasks(log.columns)
    for task in tasks:
        arrays[task["active"]] = col(task["active"])
        arrays[task["value"]] = col(task["value"])
    if "excluded_joint" in index:
        arrays["excluded_joint"] = col("excluded_joint")
    contacts = []  # bodies with a force arrow
    for c in log.columns:
        match = _CONTACT_VECTOR_RE.match(c)
        body = match.group(1) if match else ""
        vector = [f"{body}_contact_{a}_m" for a in "xyz"] + [f"{body}_contact_f{a}_N" for a in "xyz"]
        if match and all(v in index for v in vector):
            arrays[f"contact_{body}"] = np.column_stack([col(v) for v in vector])
            contacts.append(body)
    series = _series(log, ctx, tasks, col, group, arrays)

    scene = {
        "name": ctx.name, "title": ctx.title, "status": ctx.status, "reason": ctx.reason,
        "camera": {"fx_px": ctx.fx_px, "fy_px": ctx.fy_px, "cx_px": ctx.cx_px, "cy_px": ctx.cy_px,
                   "width_px": ctx.width_px, "height_px": ctx.height_px},
        "p_star": ctx.p_star.tolist(),
        "markers_world_m": None if ctx.markers_world_m is None else ctx.markers_world_m.tolist(),
        "station": None if ctx.station_position_m is None or ctx.station_rotation is None else {
            "position_m": ctx.station_position_m.tolist(), "rotation": ctx.station_rotation.tolist(),
            "face_half_m": ctx.marker_side_m if ctx.marker_side_m is not None else 0.3},
        "target_m": None if ctx.docked_camera_position_m is None else ctx.docked_camera_position_m.tolist(),
        "target_label": ctx.camera_target_label,
        "bodies": _bodies(ctx),
        "contacts": contacts,
    }
    return {
        "format": FORMAT_VERSION,
        "scene": scene,
        "vehicle": vehicle,
        "set_tasks": tasks,
        "series": series,
        "n_frames": len(rows),
        "n_rows": int(log.n_logged),
        "colors": {key: C.hex_color(color) for key, color in (
            ("feature", C.FEATURE), ("desired", C.DESIRED), ("active", C.ACTIVE), ("base_path", C.BASE_PATH),
            ("camera_path", C.CAMERA_PATH), ("vehicle", C.VEHICLE), ("module", C.JOINT_DOT),
            ("obstacle", C.OBSTACLE), ("station", C.STATION))},
        "arrays": {name: _encode(a) for name, a in arrays.items()},
        "camera_images": _camera_images(data.camera_frames if camera_images is None and isinstance(data, Run)
                                        else camera_images or ()),
    }


def _camera_images(frames) -> list[dict]:
    """At most MAX_CAMERA_IMAGES of the frames [(t_s, PNG bytes)], evenly chosen, as data URLs."""
    frames = list(frames)
    if len(frames) > MAX_CAMERA_IMAGES:
        frames = [frames[i] for i in np.linspace(0, len(frames) - 1, MAX_CAMERA_IMAGES).round().astype(int)]
    return [{"t_s": float(t), "src": "data:image/png;base64," + base64.b64encode(png).decode("ascii")}
            for t, png in frames]


def _vehicle(ctx: FigureContext) -> dict | None:
    """The vehicle's links and collision shapes (in link frames), and the camera mount; None without a model."""
    plant = ctx.plant
    if plant is None:
        return None
    from uvms.model.shapes import default_hull

    description = plant.description
    shapes = description.shapes or default_hull(description)
    mount = description.camera
    return {
        "links": [{"name": link.name, "length_m": link.length_m, "radius_m": link.radius_m,
                   "module": link.length_m < 0.2}  # (a joint module, as uvms.viz.scene.MODULE_LENGTH_M)
                  for link in description.links],
        "shapes": [dict(_shape_params(placed.shape), name=placed.name, link=placed.link,
                        quaternion=_quaternions(placed.rotation[None])[0].tolist(),
                        position_m=placed.position_m.tolist()) for placed in shapes if placed.link is not None],
        "camera": None if mount is None else {
            "link": mount.link, "position_m": np.asarray(mount.position_m, float).tolist(),
            "quaternion": _quaternions(np.asarray(mount.rotation, float)[None])[0].tolist()},
    }


def _shape_params(shape) -> dict:
    """{"shape": kind, its parameters} of a :mod:`uvms.model.shapes` shape."""
    kind = type(shape).__name__.lower()
    fields = {"sphere": ("radius_m",), "capsule": ("radius_m", "half_length_m"), "box": ("half_extents_m",),
              "plane": (), "cone": ("seat_radius_m", "mouth_radius_m", "depth_m", "wall_thickness_m")}[kind]
    out = {"shape": kind}
    for name in fields:
        value = getattr(shape, name)
        out[name] = [float(v) for v in value] if isinstance(value, tuple) else float(value)
    return out


def _bodies(ctx: FigureContext) -> list[dict]:
    """The environment bodies to draw: ``scene["bodies"]`` as given, and the obstacle sphere (d_r, with d_min)."""
    bodies = [dict(b) for b in ctx.bodies]
    obstacle = next((b for b in bodies if b.get("name") == "obstacle"), None)
    if ctx.obstacle_enabled and obstacle is None:
        bodies.append({"name": "obstacle", "shape": "sphere", "position_m": ctx.obstacle_center_m.tolist(),
                       "radius_m": ctx.obstacle_radius_m, "d_min_m": ctx.d_min_m})
    elif obstacle is not None and ctx.d_min_m is not None:
        obstacle.setdefault("d_min_m", ctx.d_min_m)
    return bodies


def _link_poses(log: Log, ctx: FigureContext, frames: np.ndarray, index: dict) -> np.ndarray | None:
    """(n_frames, n_bodies, 7): every link's origin [m] and attitude quaternion (x, y, z, w), world NED; NaN where
    the logged configuration is not finite."""
    from uvms.dynamics import link_poses

    plant = ctx.plant
    names = ["base_x_m", "base_y_m", "base_z_m", "base_qw", "base_qx", "base_qy", "base_qz"]
    names += log.group_names("theta")
    if len(names) != plant.nq or not all(n in index for n in names):
        return None
    q_all = frames[:, [index[n] for n in names]]
    norms = np.linalg.norm(q_all[:, 3:7], axis=1)
    ok = np.isfinite(q_all).all(axis=1) & (norms > 0.0)
    q_all[ok, 3:7] /= norms[ok, None]
    T = np.full((len(frames), plant.n_bodies, 4, 4), np.nan)
    for k in np.flatnonzero(ok):
        T[k] = link_poses(plant, q_all[k])
    out = np.full((len(frames), plant.n_bodies, 7), np.nan)
    out[ok, :, :3] = T[ok, :, :3, 3]
    out[ok, :, 3:] = _quaternions(T[ok, :, :3, :3].reshape(-1, 3, 3)).reshape(-1, plant.n_bodies, 4)
    return out


def _quaternions(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (x, y, z, w) of rotation matrices (n, 3, 3), each from the largest of its four squared
    terms (w², x², y², z²), so no division by a small number."""
    R = np.asarray(R, dtype=float).reshape(-1, 3, 3)
    d = np.stack([R[:, 0, 0] + R[:, 1, 1] + R[:, 2, 2], R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]], axis=1)
    case = d.argmax(axis=1)
    q = np.empty((len(R), 4))
    w = case == 0
    s = 2.0 * np.sqrt(np.maximum(1.0 + d[w, 0], 0.0))
    q[w] = np.stack([(R[w, 2, 1] - R[w, 1, 2]) / s, (R[w, 0, 2] - R[w, 2, 0]) / s, (R[w, 1, 0] - R[w, 0, 1]) / s,
                     0.25 * s], axis=1)
    for i in range(3):  # x, y or z largest
        j, m = (i + 1) % 3, (i + 2) % 3
        c = case == i + 1
        s = 2.0 * np.sqrt(np.maximum(1.0 + R[c, i, i] - R[c, j, j] - R[c, m, m], 0.0))
        q[c, i] = 0.25 * s
        q[c, j] = (R[c, j, i] + R[c, i, j]) / s
        q[c, m] = (R[c, m, i] + R[c, i, m]) / s
        q[c, 3] = (R[c, m, j] - R[c, j, m]) / s
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _set_tasks(columns) -> list[dict]:
    """The set tasks of the log: {"name", "value" (its quantity column, e.g. obstacle_distance_m), "active"}, from
    the columns of a set-task block (:class:`uvms.sim.channels.LogSpec`: quantity, its rate, the prior
    acceleration, ``<name>_task_active``)."""
    columns = list(columns)
    tasks = []
    for i, c in enumerate(columns):
        if c.endswith("_task_active") and i >= 3 and columns[i - 3].startswith(c[: -len("task_active")]):
            tasks.append({"name": c[: -len("_task_active")], "value": columns[i - 3], "active": c})
    return tasks


def _series(log: Log, ctx: FigureContext, tasks: list[dict], col, group, arrays: dict) -> list[dict]:
    """The time series plotted beside the view (each adds its arrays, ``series_<column>``, to ``arrays``)."""
    series = []

    def add(title, columns, labels, values, *, unit="", scale=1.0, log_scale=False, refs=(), shade=None,
            colors=None):
        values = np.asarray(values, dtype=float)
        values = values.reshape(len(values), -1) if len(values) else np.zeros((0, len(columns)))  # (no period run)
        keys = []
        for i, column in enumerate(columns):
            key = column if column in arrays else f"series_{column}"
            arrays.setdefault(key, values[:, i])
            keys.append(key)
        series.append({"title": title, "unit": unit, "arrays": keys, "labels": list(labels), "scale": scale,
                       "log": log_scale, "refs": list(refs), "shade": shade,
                       "colors": colors or [C.indexed_color(i) for i in range(len(columns))]})

    def limits(value: float | None) -> list[dict]:
        if value is None:
            return []
        return [{"value": v, "label": "limit", "color": "#000000"} for v in (value, -value)]

    if "feature_error_norm" in log:
        refs = [] if ctx.docking_feature_error is None else [
            {"value": ctx.docking_feature_error, "label": "docking criterion", "color": "#000000"}]
        add("feature error ‖p − p*‖", ["feature_error_norm"], ["‖p − p*‖"], col("feature_error_norm"),
            log_scale=True, refs=refs, colors=[C.hex_color(C.FEATURE)])
    elif "camera_position_error_m" in log:
        add("camera position error", ["camera_position_error_m"], ["error"], col("camera_position_error_m"),
            unit="m", log_scale=True, colors=[C.hex_color(C.FEATURE)])
    for task in tasks:
        refs = []
        if task["name"] == "obstacle" and ctx.obstacle_enabled:
            refs.append({"value": ctx.obstacle_radius_m, "label": "d_r", "color": C.hex_color(C.SAFETY_LIMIT)})
            if ctx.d_min_m is not None:
                refs.append({"value": ctx.d_min_m, "label": "d_min", "color": C.hex_color(C.SET_BOUND)})
        quantity = task["value"][len(task["name"]) + 1:]
        add(f"{task['name']} {quantity.rsplit('_', 1)[0]}", [task["value"]], [task["name"]], col(task["value"]),
            unit=quantity.rsplit("_", 1)[-1] if "_" in quantity else "", refs=refs, shade=task["active"],
            colors=["#000000"])
    clearances = [c for c in log.columns if _CLEARANCE_RE.match(c)]
    if clearances:
        add("hull clearance", clearances, [_CLEARANCE_RE.match(c).group(1) for c in clearances],
            np.column_stack([col(c) for c in clearances]), unit="m",
            refs=[{"value": 0.0, "label": "contact", "color": "#000000"}])
    thrust = log.group_names("thrust")
    if thrust:
        limit = float(np.max(ctx.thrust_limits_N)) if len(ctx.thrust_limits_N) else None
        add("thruster forces", thrust, [f"T{i + 1}" for i in range(len(thrust))], group("thrust"), unit="N",
            refs=limits(limit))
    theta = log.group_names("theta")
    if theta:
        add("joint angles", theta, [f"θ{i + 1}" for i in range(len(theta))], group("theta"), unit="deg",
            scale=180.0 / math.pi)
    magnitudes = [c for c in log.columns if _CONTACT_MAGNITUDE_RE.match(c)]
    if magnitudes:
        add("contact forces", magnitudes, [_CONTACT_MAGNITUDE_RE.match(c).group(1) for c in magnitudes],
            np.column_stack([col(c) for c in magnitudes]), unit="N")
    return series


def _encode(a: np.ndarray) -> dict:
    dtype = "<u4" if a.dtype.kind in "ui" else "<f4"
    a = np.ascontiguousarray(a, dtype=dtype)
    return {"dtype": "uint32" if dtype == "<u4" else "float32", "shape": list(a.shape),
            "data": base64.b64encode(a.tobytes()).decode("ascii")}


def _decode(spec: dict) -> np.ndarray:
    dtype = {"uint32": "<u4", "float32": "<f4"}[spec["dtype"]]
    return np.frombuffer(base64.b64decode(spec["data"]), dtype=dtype).reshape(spec["shape"])


# --- the page ---------------------------------------------------------------------------------------------------
def _asset(name: str) -> str:
    return (resources.files("uvms.viz") / "web" / name).read_text(encoding="utf-8")


def replay_html(data, ctx: FigureContext | None = None, *, fps: float = FPS, max_frames: int = MAX_FRAMES,
                camera_images=None) -> bytes:
    """The replay page of a run (:func:`replay_data` inlined with the viewer and the page's script), as the bytes
    of an HTML file (UTF-8)."""
    payload = replay_data(data, ctx, fps=fps, max_frames=max_frames, camera_images=camera_images)
    scene = payload["scene"]
    title = f"uvms replay: {scene['name'] or 'run'}" + ("" if scene["status"] == "ok" else f" ({scene['status']})")
    # "<" never appears in the JSON text (written as \u003c), so no "</script>" can end the data early
    data_json = json.dumps(jsonable(payload), separators=(",", ":"), allow_nan=False).replace("<", "\\u003c")
    viewer = _asset("meshcat.min.js")
    if "</script" in viewer.lower():
        raise ValueError("the viewer script contains '</script': it cannot be inlined as is")
    page = _asset("replay.html")
    for token, text in (("{{TITLE}}", html.escape(title)), ("/*{{CSS}}*/", _asset("replay.css")),
                        ("{{DATA}}", data_json), ("/*{{VIEWER}}*/", viewer), ("/*{{APP}}*/", _asset("replay.js"))):
        head, sep, tail = page.partition(token)
        if not sep:
            raise ValueError(f"the page template has no {token}")
        page = head + text + tail
    return page.encode("utf-8")


def write_replay(data, path: str | Path, ctx: FigureContext | None = None, **options) -> Path:
    """Write the page of :func:`replay_html` to ``path`` whole (temporary file and rename); return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_bytes_atomic(path, replay_html(data, ctx, **options))
    return path


def read_replay(source: str | Path | bytes) -> dict:
    """The data of a replay page (a path, or the page's bytes), with ``arrays`` decoded into numpy arrays."""
    text = source.decode("utf-8") if isinstance(source, bytes) else Path(source).read_text(encoding="utf-8")
    match = _DATA_RE.search(text)
    if match is None:
        raise ValueError(f"not a uvms replay page (no <script id={_DATA_ID!r}>)")
    payload = json.loads(match.group(1))
    payload["arrays"] = {name: _decode(spec) for name, spec in payload["arrays"].items()}
    return payload
