"""The topics of a run's ROS 2 bag, one builder per family, from a :class:`Export` (the run folder, the rows
exported, their stamps, the vehicle and its URDF).

A topic with one message per exported row holds them as ``rows`` ((n, size) CDR bytes, :mod:`uvms.export.cdr`);
a topic with messages at times of their own (latched ones at the first stamp, the camera's frames) as ``sparse``
(stamp, bytes) pairs. The types are ROS 2 standard messages; ``docs/ros2.md`` lists every topic and why it has
its type.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from uvms.export import ros as R
from uvms.export.cdr import FixedLayout
from uvms.export.frames import R_FRD_FLU, body_pose_enu_flu, frame_pose_enu, quaternions_xyzw
from uvms.export.markers import environment_markers
from uvms.export.robot import (
    BASE_FRAME,
    WORLD_FRAME,
    RobotTree,
    camera_poses,
    link_poses_of,
    moving_joint_names,
)
from uvms.export.runfolder import RunFolder
from uvms.model.urdf_export import CAMERA_LINK
from uvms.model.vehicle import VehicleModel

MAX_PATH_POSES = 2000
"""Poses a path (``/base_path``, ``/camera_path``) holds at most: evenly spaced rows, first and last included."""
_NS = 1_000_000_000


@dataclass
class Topic:
    """One topic: its name, type, whether it is latched (transient local), and its messages."""

    name: str
    msgtype: str
    latched: bool = False
    rows: np.ndarray | None = None
    sparse: list[tuple[int, bytes]] = field(default_factory=list)

    @property
    def count(self) -> int:
        return (0 if self.rows is None else len(self.rows)) + len(self.sparse)


@dataclass(frozen=True, eq=False)
class Export:
    """What the builders share: ``run``, ``rows`` (the indices of the exported rows), ``ns`` (their stamps),
    ``model``, ``urdf`` and ``tree``; ``rb`` is :func:`uvms.export.ros.rosbags`."""

    run: RunFolder
    rows: np.ndarray
    ns: np.ndarray
    model: VehicleModel
    urdf: str
    tree: RobotTree
    rb: object

    @property
    def T(self):
        return self.rb.T

    @cached_property
    def T_world_link(self) -> np.ndarray:
        """(n, n_bodies, 4, 4) the link poses of the exported rows (NED/FRD), computed once."""
        return link_poses_of(self.model, self.run.configurations()[self.rows])

    def col(self, name: str) -> np.ndarray:
        return self.run.column(name)[self.rows]

    def block(self, names: list[str]) -> np.ndarray:
        return self.run.block(names)[self.rows]

    def layout(self, msgtype: str, build, columns: dict) -> np.ndarray:
        """The CDR rows of a per-row topic: ``build`` as :class:`FixedLayout` takes it, its stamp the row's
        (columns ``sec`` and ``nanosec``)."""
        columns = dict(columns, sec=self.ns // _NS, nanosec=self.ns % _NS)
        return FixedLayout(self.rb.ts, msgtype, build).encode(columns, len(self.rows))

    def serialize(self, message) -> bytes:
        return bytes(self.rb.ts.serialize_cdr(message, message.__msgtype__))

    @property
    def first_ns(self) -> int:
        return int(self.ns[0])


# --- the robot ---------------------------------------------------------------------------------------------------
def robot_description(x: Export) -> list[Topic]:
    """``/robot_description``: the URDF, latched (as robot_state_publisher offers it)."""
    msg = x.T.String(data=x.urdf)
    return [Topic("/robot_description", msg.__msgtype__, True, sparse=[(x.first_ns, x.serialize(msg))])]


def _transforms(x: Export, edges, ns: int | None = None, v=None) -> list:
    """TransformStamped of every edge: at sample 0 stamped ``ns`` (static), or from the probe ``v``."""
    T = x.T
    out = []
    for k, e in enumerate(edges):
        if v is None:
            q = quaternions_xyzw(e.R[0])
            tr = T.Transform(translation=R.vector3(T, e.p[0]), rotation=R.quaternion(T, q))
            head = R.header(T, ns, e.parent)
        else:
            tr = T.Transform(translation=T.Vector3(x=v.f8(f"{k}.x"), y=v.f8(f"{k}.y"), z=v.f8(f"{k}.z")),
                             rotation=T.Quaternion(x=v.f8(f"{k}.qx"), y=v.f8(f"{k}.qy"), z=v.f8(f"{k}.qz"),
                                                   w=v.f8(f"{k}.qw")))
            head = R.probe_header(T, v, e.parent)
        out.append(T.TransformStamped(header=head, child_frame_id=e.child, transform=tr))
    return out


def tf(x: Export) -> list[Topic]:
    """``/tf_static`` (latched, once) and ``/tf`` (every row): :class:`~uvms.export.robot.RobotTree`."""
    T = x.T
    static = T.TFMessage(transforms=_transforms(x, x.tree.static_transforms(), x.first_ns))
    edges = x.tree.moving_transforms(x.T_world_link)
    columns = {}
    for k, e in enumerate(edges):
        q = quaternions_xyzw(e.R)
        for i, a in enumerate("xyz"):
            columns[f"{k}.{a}"] = e.p[:, i]
        for i, a in enumerate(("qx", "qy", "qz", "qw")):
            columns[f"{k}.{a}"] = q[:, i]
    rows = x.layout(T.TFMessage.__msgtype__, lambda v: T.TFMessage(transforms=_transforms(x, edges, v=v)), columns)
    return [Topic("/tf_static", static.__msgtype__, True, sparse=[(x.first_ns, x.serialize(static))]),
            Topic("/tf", static.__msgtype__, rows=rows)]


def joint_states(x: Export) -> list[Topic]:
    """``/joint_states``: every joint the URDF moves. A manipulator joint's angle, rate and torque (the log's
    ``theta_j_rad``, ``theta_dot_j_rad_s``, ``joint_torque_j_Nm``); a thruster's propeller (uvms does not spin
    it) at angle 0 and rate 0, its effort NaN (the thrust is a force: ``/thrusters/force``)."""
    T, d = x.T, x.model.description
    names = moving_joint_names(x.urdf)
    arm = {j.name: k + 1 for k, j in enumerate(d.joints)}
    columns = {}
    for i, name in enumerate(names):
        k = arm.get(name)
        columns[f"p{i}"] = x.col(f"theta_{k}_rad") if k else 0.0
        columns[f"v{i}"] = x.col(f"theta_dot_{k}_rad_s") if k and f"theta_dot_{k}_rad_s" in x.run else 0.0
        columns[f"e{i}"] = x.col(f"joint_torque_{k}_Nm") if k and f"joint_torque_{k}_Nm" in x.run else np.nan

    def build(v):
        return T.JointState(header=R.probe_header(T, v, ""), name=names,
                            position=np.array([v.f8(f"p{i}") for i in range(len(names))]),
                            velocity=np.array([v.f8(f"v{i}") for i in range(len(names))]),
                            effort=np.array([v.f8(f"e{i}") for i in range(len(names))]))

    return [Topic("/joint_states", T.JointState.__msgtype__, rows=x.layout(T.JointState.__msgtype__, build, columns))]


def clock(x: Export) -> list[Topic]:
    """``/clock``: the simulated time of every row (``ros2 bag play --clock`` publishes its own; this one is for
    tools that read the bag)."""
    T = x.T
    rows = x.layout(T.Clock.__msgtype__, lambda v: T.Clock(clock=T.Time(sec=v.i4("sec"), nanosec=v.u4("nanosec"))),
                    {})
    return [Topic("/clock", T.Clock.__msgtype__, rows=rows)]


# --- arrays and scalars -----------------------------------------------------------------------------------------
def _array_topic(x: Export, name: str, values: np.ndarray, dims: list[tuple[str, int]]) -> Topic:
    """A per-row std_msgs/Float64MultiArray of ``values`` (n, k), row-major in ``dims``."""
    T = x.T
    k = values.shape[1]
    template = R.multi_array(T, np.zeros(k), dims)
    columns = {f"d{i}": values[:, i] for i in range(k)}

    def build(v):
        return T.Float64MultiArray(layout=template.layout, data=np.array([v.f8(f"d{i}") for i in range(k)]))

    return Topic(name, T.Float64MultiArray.__msgtype__, rows=x.layout(T.Float64MultiArray.__msgtype__, build,
                                                                      columns))


def _scalar_topic(x: Export, name: str, values: np.ndarray, kind: str = "f8") -> Topic:
    """A per-row std_msgs/Float64 (``kind`` "f8"), Bool ("u1") or Int32 ("i4") of ``values`` (n,)."""
    T = x.T
    cls = {"f8": T.Float64, "u1": T.Bool, "i4": T.Int32}[kind]
    build = {"f8": lambda v: cls(data=v.f8("data")), "u1": lambda v: cls(data=v.u1("data")),
             "i4": lambda v: cls(data=v.i4("data"))}[kind]
    values = np.asarray(values, dtype=float)
    data = values != 0.0 if kind == "u1" else np.rint(values).astype(np.int64) if kind == "i4" else values
    return Topic(name, cls.__msgtype__, rows=x.layout(cls.__msgtype__, build, {"data": data}))


def actuators(x: Export) -> list[Topic]:
    """``/thrusters/force``: the thrust of every thruster [N], positive along its axis, in the vehicle's order
    (that of the URDF's thruster joints), as std_msgs/Float64MultiArray (dimension ``thruster``): the actuator
    vector of a period, as ros2_control's forward command controllers carry one. The joint torques are the
    efforts of ``/joint_states``."""
    names = x.run.numbered("thrust", "_N")
    if not names:
        return []
    return [_array_topic(x, "/thrusters/force", x.block(names), [("thruster", len(names))])]


def features(x: Export) -> list[Topic]:
    """The image features, normalized image coordinates (x = X/Z, y = Y/Z in the camera's optical frame), as
    std_msgs/Float64MultiArray (N × 2: dimensions ``feature`` and ``xy``): ``/camera/features`` (the ideal ones,
    ``feature_u_i``/``feature_v_i``), ``/camera/features/detected`` (``detected_u_i``/``detected_v_i`` of a rendered
    camera, NaN where a marker was not found), ``/camera/features/desired`` (p*, latched, once) and
    ``/camera/feature_error`` (‖p − p*‖, std_msgs/Float64)."""
    out = []
    for topic, prefix in (("/camera/features", "feature"), ("/camera/features/detected", "detected")):
        u, v = x.run.numbered(f"{prefix}_u"), x.run.numbered(f"{prefix}_v")
        if u and len(u) == len(v):
            uv = np.stack([x.block(u), x.block(v)], axis=-1).reshape(len(x.rows), -1)
            out.append(_array_topic(x, topic, uv, [("feature", len(u)), ("xy", 2)]))
    p_star = np.asarray(x.run.scene.get("p_star") or [], dtype=float)
    if len(p_star):
        msg = R.multi_array(x.T, p_star, [("feature", len(p_star) // 2), ("xy", 2)])
        out.append(Topic("/camera/features/desired", msg.__msgtype__, True, sparse=[(x.first_ns, x.serialize(msg))]))
    if "feature_error_norm" in x.run:
        out.append(_scalar_topic(x, "/camera/feature_error", x.col("feature_error_norm")))
    return out


_TASK_ACTIVE = re.compile(r"^(.+)_task_active$")


def set_tasks(x: Export) -> list[Topic]:
    """Per set task ``<task>`` of the log (columns ``<task>_<quantity>_<unit>``, its rate, prior acceleration,
    ``<task>_task_active``): ``/set_tasks/<task>/<quantity>_<unit>`` (std_msgs/Float64, e.g. ``distance_m``) and
    ``/set_tasks/<task>/active`` (std_msgs/Bool); ``/set_tasks/excluded_joint`` (std_msgs/Int32, the joint the
    active tasks took, 1-based, 0 none; ``excluded_joint_2``... as ``/set_tasks/excluded_joint_2``)."""
    out = []
    columns = list(x.run.columns)
    for i, c in enumerate(columns):
        match = _TASK_ACTIVE.match(c)
        if match and i >= 3 and columns[i - 3].startswith(match.group(1) + "_"):
            task, value = match.group(1), columns[i - 3]
            out.append(_scalar_topic(x, f"/set_tasks/{task}/{value[len(task) + 1:]}", x.col(value)))
            out.append(_scalar_topic(x, f"/set_tasks/{task}/active", x.col(c), "u1"))
    for c in columns:
        if c == "excluded_joint" or re.fullmatch(r"excluded_joint_\d+", c):
            out.append(_scalar_topic(x, f"/set_tasks/{c}", x.col(c), "i4"))
    return out


# --- wrenches ----------------------------------------------------------------------------------------------------
def _wrench_topic(x: Export, name: str, frame: str, force: np.ndarray, torque: np.ndarray) -> Topic:
    """A per-row geometry_msgs/WrenchStamped in ``frame`` of ``force`` and ``torque`` (n, 3)."""
    T = x.T
    columns = {f"{k}{a}": w[:, i] for k, w in (("f", force), ("m", torque)) for i, a in enumerate("xyz")}

    def build(v):
        return T.WrenchStamped(header=R.probe_header(T, v, frame), wrench=T.Wrench(
            force=T.Vector3(x=v.f8("fx"), y=v.f8("fy"), z=v.f8("fz")),
            torque=T.Vector3(x=v.f8("mx"), y=v.f8("my"), z=v.f8("mz"))))

    return Topic(name, T.WrenchStamped.__msgtype__, rows=x.layout(T.WrenchStamped.__msgtype__, build, columns))


_CONTACT = re.compile(r"^(.+)_contact_force_N$")


def contacts(x: Export) -> list[Topic]:
    """Per environment body ``<body>`` of the log: ``/contact/<body>/clearance_m`` (the hull's distance to it) and
    ``/contact/<body>/force_N`` (the magnitude of its contact force), std_msgs/Float64; and, when the log has the
    force on the vehicle (``<body>_contact_fx_N``... world NED, with its point of application
    ``<body>_contact_x_m``... when known), ``/contact/<body>/wrench``: geometry_msgs/WrenchStamped in
    ``base_link`` (FLU), the torque about the base's origin (0 without a point, and while the body does not
    push)."""
    out = []
    for c in x.run.columns:
        match = _CONTACT.match(c)
        if not match:
            continue
        body = match.group(1)
        if f"{body}_clearance_m" in x.run:
            out.append(_scalar_topic(x, f"/contact/{body}/clearance_m", x.col(f"{body}_clearance_m")))
        out.append(_scalar_topic(x, f"/contact/{body}/force_N", x.col(c)))
        vector = [f"{body}_contact_f{a}_N" for a in "xyz"]
        if all(v in x.run for v in vector):
            R_ned_base, p_ned_base = x.T_world_link[:, 0, :3, :3], x.T_world_link[:, 0, :3, 3]
            f_ned = x.block(vector)
            point = [f"{body}_contact_{a}_m" for a in "xyz"]
            r_ned = x.block(point) - p_ned_base if all(v in x.run for v in point) else np.zeros_like(f_ned)
            r_ned[~np.isfinite(r_ned)] = 0.0  # no centre of pressure while the body does not push (and F = 0)
            f, r = (_in_base_flu(R_ned_base, w) for w in (f_ned, r_ned))
            out.append(_wrench_topic(x, f"/contact/{body}/wrench", BASE_FRAME, f, np.cross(r, f)))
    return out


def observer(x: Export) -> list[Topic]:
    """``/observer/wrench``: the disturbance observer's estimate τ̂_ext of the external base wrench (the log's
    ``tau_ext_fx_N``... in the base frame, FRD), as geometry_msgs/WrenchStamped in ``base_link`` (FLU)."""
    names = [f"tau_ext_{c}" for c in ("fx_N", "fy_N", "fz_N", "mx_Nm", "my_Nm", "mz_Nm")]
    if not all(n in x.run for n in names):
        return []
    w = x.block(names)
    return [_wrench_topic(x, "/observer/wrench", BASE_FRAME, w[:, :3] @ R_FRD_FLU.T, w[:, 3:] @ R_FRD_FLU.T)]


def _in_base_flu(R_ned_base: np.ndarray, w_ned: np.ndarray) -> np.ndarray:
    """Vectors (n, 3) of the NED world in the base's FLU frame: F R_ned_baseᵀ w."""
    return np.einsum("nji,nj->ni", R_ned_base, w_ned) @ R_FRD_FLU.T


def _in_base_flu(R_ned_base: np.ndarray, w_ned: np.ndarray) -> np.ndarray:
    """Vectors (n, 3) of the NED world in the base's FLU frame: F R_ned_baseᵀ w."""
    return np.einsum("nji,nj->ni", R_ned_base, w_ned) @ R_FRD_FLU.T


# --- the scene ---------------------------------------------------------------------------------------------------
def _path_rows(x: Export) -> np.ndarray:
    n = len(x.rows)
    return np.unique(np.linspace(0, n - 1, min(n, MAX_PATH_POSES)).round().astype(int))


def environment(x: Export) -> list[Topic]:
    """``/environment/markers`` (visualization_msgs/MarkerArray, latched, once: :mod:`uvms.export.markers`), and
    the paths of the base (``/base_path``) and of the camera (``/camera_path``), nav_msgs/Path in ``world``,
    latched, once, the whole run (at most :data:`MAX_PATH_POSES` poses)."""
    T = x.T
    picks = _path_rows(x)
    T_link = x.T_world_link[picks]
    R_base, p_base = T_link[:, 0, :3, :3], T_link[:, 0, :3, 3]
    markers = environment_markers(T, x.run.scene, x.first_ns, WORLD_FRAME, around_ned=p_base)
    out = [Topic("/environment/markers", markers.__msgtype__, True, sparse=[(x.first_ns, x.serialize(markers))])]
    paths = {"/base_path": body_pose_enu_flu(R_base, p_base)}
    Tc = camera_poses(x.model, T_link)
    if Tc is not None:
        paths["/camera_path"] = frame_pose_enu(Tc[:, :3, :3], Tc[:, :3, 3])
    for name, (R_enu, p_enu) in paths.items():
        quats = quaternions_xyzw(R_enu)
        poses = [T.PoseStamped(header=R.header(T, int(x.ns[k]), WORLD_FRAME), pose=R.pose(T, p, qq))
                 for k, p, qq in zip(picks, p_enu, quats)]
        msg = T.Path(header=R.header(T, x.first_ns, WORLD_FRAME), poses=poses)
        out.append(Topic(name, msg.__msgtype__, True, sparse=[(x.first_ns, x.serialize(msg))]))
    return out


def camera(x: Export) -> list[Topic]:
    """The rendered camera's frames, when the run folder has them (``camera/frames.csv``):
    ``/camera/image/compressed`` (sensor_msgs/CompressedImage, the PNG as written) and ``/camera/camera_info``
    (sensor_msgs/CameraInfo: the pinhole intrinsics of ``scene["camera"]``, no distortion), in ``camera_optical``
    at each frame's time; and ``/camera/features/image_markers`` (visualization_msgs/ImageMarker, POINTS in
    pixels, ``ns`` "ideal" and "detected"): the features of the log's row at or before the frame, drawn over the
    image by Foxglove's Image panel."""
    frames = x.run.camera_frames
    if not frames:
        return []
    T = x.T
    cam = x.run.scene.get("camera") or {}
    fx, fy = float(cam.get("fx_px", 500.0)), float(cam.get("fy_px", 500.0))
    cx, cy = float(cam.get("cx_px", 320.0)), float(cam.get("cy_px", 240.0))
    images, infos, overlays = [], [], []
    t_rows = x.col("t_s")
    feature_sets = [(ns_, x.run.numbered(f"{prefix}_u"), x.run.numbered(f"{prefix}_v"), rgba)
                    for ns_, prefix, rgba in (("ideal", "feature", (0.2, 0.9, 0.2, 1.0)),
                                              ("detected", "detected", (1.0, 0.3, 0.1, 1.0)))]
    for frame in frames:
        ns = int(stamps_ns(np.array([frame.t_s]))[0])
        row = int(x.rows[max(0, np.searchsorted(t_rows, frame.t_s, side="right") - 1)])
        for k, (name, u, v, rgba) in enumerate(feature_sets):
            if not u or len(u) != len(v):
                continue
            xy = np.column_stack([x.run.data[row, [x.run.columns.index(c) for c in u]],
                                  x.run.data[row, [x.run.columns.index(c) for c in v]]])
            xy = xy[np.all(np.isfinite(xy), axis=1)]
            marker = T.ImageMarker(
                header=R.header(T, ns, CAMERA_LINK), ns=name, id=k, type=T.ImageMarker.POINTS,
                action=T.ImageMarker.ADD, position=R.point(T, (0.0, 0.0, 0.0)), scale=6.0,
                outline_color=R.color(T, rgba), filled=1, fill_color=R.color(T, rgba),
                lifetime=T.Duration(sec=0, nanosec=0),
                points=[R.point(T, (fx * a + cx, fy * b + cy, 0.0)) for a, b in xy], outline_colors=[])
            overlays.append((ns, x.serialize(marker)))
        data = np.frombuffer(frame.path.read_bytes(), dtype=np.uint8)
        fmt = "png" if frame.path.suffix.lower() == ".png" else frame.path.suffix.lower().lstrip(".")
        image = T.CompressedImage(header=R.header(T, ns, CAMERA_LINK), format=fmt, data=data)
        info = T.CameraInfo(
            header=R.header(T, ns, CAMERA_LINK), height=int(cam.get("height_px", 480)),
            width=int(cam.get("width_px", 640)), distortion_model="plumb_bob", d=np.zeros(5),
            k=np.array([fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0]), r=np.eye(3).ravel(),
            p=np.array([fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0]), binning_x=0, binning_y=0,
            roi=T.RegionOfInterest(x_offset=0, y_offset=0, height=0, width=0, do_rectify=False))
        images.append((ns, x.serialize(image)))
        infos.append((ns, x.serialize(info)))
    return [Topic("/camera/image/compressed", T.CompressedImage.__msgtype__, sparse=images),
            Topic("/camera/camera_info", T.CameraInfo.__msgtype__, sparse=infos),
            Topic("/camera/features/image_markers", T.ImageMarker.__msgtype__, sparse=overlays)]


EPOCH_NS = 946_684_800 * _NS
"""The bag's time of t_s = 0: 2000-01-01T00:00:00Z, fixed so that a run's bag is the same whenever it is written
(and not 0, which tf2 reads as "the latest")."""


def stamps_ns(t_s: np.ndarray) -> np.ndarray:
    """The bag's stamps [ns] of simulated times ``t_s``: EPOCH_NS + t_s, to the nanosecond."""
    return EPOCH_NS + np.rint(np.asarray(t_s, dtype=float) * 1e9).astype(np.int64)


BUILDERS = (robot_description, tf, joint_states, clock, actuators, features, set_tasks, contacts, observer,
            environment, camera)
"""Every topic family, in the order their topics are registered."""
