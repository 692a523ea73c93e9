"""uvms export --ros2-bag (issue #26): a run folder as a ROS 2 bag, read back with rosbags' AnyReader and with the
mcap package; the tf tree composes to uvms's poses; /robot_description parses with Pinocchio and yourdfpy and
names the joints of /joint_states; a synthetic folder with a rendered camera, detected features and contact
vectors gets those topics; the Foxglove layout plots only topics the bag has.

The run is a real 1 s docking run (``conftest.py``); the bag of the synthetic folder is written from a copy of it.
"""

from __future__ import annotations

import csv
import io
import json
import shutil
from collections import Counter
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from uvms.cli import main
from uvms.dynamics import frame_pose, link_poses
from uvms.errors import ConfigError
from uvms.export import check_bag_target, write_ros2_bag
from uvms.export.frames import R_ENU_NED, R_FRD_FLU
from uvms.export.robot import BASE_FRAME, WORLD_FRAME
from uvms.export.rosbag import exported_rows
from uvms.export.topics import EPOCH_NS
from uvms.model.vehicle import load_vehicle
from uvms.spatial import quat_to_rotation

PER_ROW = {
    "/tf": "tf2_msgs/msg/TFMessage", "/joint_states": "sensor_msgs/msg/JointState", "/clock": "rosgraph_msgs/msg/Clock",
    "/thrusters/force": "std_msgs/msg/Float64MultiArray", "/camera/features": "std_msgs/msg/Float64MultiArray",
    "/camera/feature_error": "std_msgs/msg/Float64", "/set_tasks/obstacle/distance_m": "std_msgs/msg/Float64",
    "/set_tasks/obstacle/active": "std_msgs/msg/Bool", "/set_tasks/excluded_joint": "std_msgs/msg/Int32",
    **{f"/contact/{b}/{q}": "std_msgs/msg/Float64" for b in ("obstacle", "station", "seabed")
       for q in ("clearance_m", "force_N")},
    **{f"/contact/{b}/wrench": "geometry_msgs/msg/WrenchStamped" for b in ("obstacle", "station", "seabed")},
}
LATCHED = {
    "/robot_description": "std_msgs/msg/String", "/tf_static": "tf2_msgs/msg/TFMessage",
    "/camera/features/desired": "std_msgs/msg/Float64MultiArray",
    "/environment/markers": "visualization_msgs/msg/MarkerArray", "/base_path": "nav_msgs/msg/Path",
    "/camera_path": "nav_msgs/msg/Path",
}


def _csv(folder: Path) -> tuple[list[str], np.ndarray]:
    with open(folder / "trajectory.csv", newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


def _read_all(bag: Path) -> dict[str, list]:
    """{topic: [(log time, message), ...]} through rosbags' AnyReader."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    out: dict[str, list] = {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        for connection, t, raw in reader.messages():
            out.setdefault(connection.topic, []).append((t, reader.deserialize(raw, connection.msgtype)))
    return out


@pytest.fixture(scope="module")
def bag(run_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("bags") / "run_bag"
    report = write_ros2_bag(run_dir, out)
    return out, report


@pytest.fixture(scope="module")
def messages(bag):
    return _read_all(bag[0])


def test_anyreader_reads_every_topic_with_its_type_and_count(run_dir, bag):
    from rosbags.highlevel import AnyReader

    out, report = bag
    _, table = _csv(run_dir)
    n = len(table)
    with AnyReader([out]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        counts = Counter(c.topic for c, _, _ in reader.messages())
    assert types == {**PER_ROW, **LATCHED}
    assert counts == {**{t: n for t in PER_ROW}, **{t: 1 for t in LATCHED}} == report.counts
    assert report.rows == n and report.mcap == out / "run_bag.mcap"


def test_mcap_reads_and_decodes_the_bag_in_time_order(bag):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    report = bag[1]
    with open(report.mcap, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        times, topics = [], Counter()
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            assert channel.message_encoding == "cdr" and schema.encoding == "ros2msg"
            times.append(message.log_time)
            topics[channel.topic] += 1
            stamp = getattr(getattr(decoded, "header", None), "stamp", None)
            if stamp is not None and channel.topic not in LATCHED:  # a message's stamp is its log time
                assert stamp.sec * 10**9 + stamp.nanosec == message.log_time
        statistics = reader.get_summary().statistics
    assert header.profile == "ros2"
    assert dict(topics) == report.counts and statistics.message_count == report.messages
    assert np.all(np.diff(times) >= 0), "log times go backwards in the file"
    assert times[0] == EPOCH_NS


def test_metadata_is_version_8_with_latched_offers(bag):
    import yaml

    info = yaml.safe_load((bag[0] / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 8 and info["storage_identifier"] == "mcap"
    for entry in info["topics_with_message_count"]:
        meta = entry["topic_metadata"]
        offers = meta["offered_qos_profiles"]
        assert isinstance(offers, str)  # version 8: the text Humble reads (9 writes a list)
        durability = yaml.safe_load(offers)[0]["durability"] if offers else None
        assert (durability == 1) == (meta["name"] in LATCHED)  # 1: transient local


def test_clock_and_stamps_follow_t_s(run_dir, messages):
    columns, table = _csv(run_dir)
    t_s = table[:, columns.index("t_s")]
    clock = [m.clock.sec * 10**9 + m.clock.nanosec for _, m in messages["/clock"]]
    assert np.array_equal(clock, EPOCH_NS + np.rint(t_s * 1e9).astype(np.int64))
    assert [t for t, _ in messages["/clock"]] == clock


def _compose(tf_static, tf_row) -> dict[str, np.ndarray]:
    """T_world_frame (4×4, ENU) of every frame of the tree, from the transforms of /tf_static and of one /tf."""
    edges = {}
    for t in list(tf_static.transforms) + list(tf_row.transforms):
        q, p = t.transform.rotation, t.transform.translation
        T = np.eye(4)
        T[:3, :3] = quat_to_rotation(np.array([q.w, q.x, q.y, q.z]))
        T[:3, 3] = p.x, p.y, p.z
        assert t.child_frame_id not in edges, f"{t.child_frame_id} has two parents"
        edges[t.child_frame_id] = (t.header.frame_id, T)
    poses = {WORLD_FRAME: np.eye(4)}

    def pose(frame):
        if frame not in poses:
            parent, T = edges[frame]
            poses[frame] = pose(parent) @ T
        return poses[frame]

    for frame in edges:
        pose(frame)
    return poses


def _ned(T_enu: np.ndarray, body: bool = True) -> np.ndarray:
    """A pose in the ENU world back in NED; a body's FLU frame back to FRD."""
    T = np.eye(4)
    T[:3, :3] = R_ENU_NED.T @ T_enu[:3, :3] @ (R_FRD_FLU if body else np.eye(3))
    T[:3, 3] = R_ENU_NED.T @ T_enu[:3, 3]
    return T


def test_tf_puts_every_link_where_the_uvms_model_does(run_dir, messages):
    columns, table = _csv(run_dir)
    model = load_vehicle("aiauv")
    d = model.description
    names = ["base_x_m", "base_y_m", "base_z_m", "base_qw", "base_qx", "base_qy", "base_qz"] + [
        f"theta_{j + 1}_rad" for j in range(model.n_joints)]
    static = messages["/tf_static"][0][1]
    rows = messages["/tf"]
    worst = 0.0
    for i in (0, len(rows) // 2, len(rows) - 1):
        q = table[i, [columns.index(c) for c in names]]
        poses = _compose(static, rows[i][1])
        T_links = link_poses(model, q)
        for b, link in enumerate(d.links):
            worst = max(worst, np.abs(_ned(poses[link.name]) - T_links[b]).max())
        worst = max(worst, np.abs(_ned(poses[BASE_FRAME]) - frame_pose(model, q, "base")).max())
        worst = max(worst, np.abs(_ned(poses["camera_optical"], body=False) - frame_pose(model, q, "camera")).max())
        for th in d.thrusters:  # the propeller's frame sits at the thruster
            p = T_links[th.link][:3, :3] @ th.position_m + T_links[th.link][:3, 3]
            worst = max(worst, np.abs(_ned(poses[f"{th.name}_propeller"])[:3, 3] - p).max())
        assert set(poses) == {WORLD_FRAME, "world_ned", BASE_FRAME, *(link.name for link in d.links),
                              *(f"{th.name}_propeller" for th in d.thrusters), "camera_optical"}
    assert worst < 1e-9


def test_robot_description_parses_and_names_the_joints_of_joint_states(messages, tmp_path):
    import pinocchio as pin
    import yourdfpy

    urdf = messages["/robot_description"][0][1].data
    js = messages["/joint_states"][0][1]
    names = list(js.name)
    assert len(names) == len(set(names)) == len(js.position) == len(js.velocity) == len(js.effort)
    model = pin.buildModelFromXML(urdf)
    assert set(model.names[1:]) == set(names)  # (names[0] is the universe)
    path = tmp_path / "robot.urdf"
    path.write_text(urdf)
    robot = yourdfpy.URDF.load(str(path), load_meshes=False, build_scene_graph=True)
    assert set(robot.actuated_joint_names) == set(names)
    # the URDF's own kinematics agree with /tf: yourdfpy's pose of the camera relative to the root link
    static, row = messages["/tf_static"][0][1], messages["/tf"][-1][1]
    js = messages["/joint_states"][-1][1]
    robot.update_cfg(dict(zip(js.name, js.position)))
    poses = _compose(static, row)
    root = robot.base_link
    for frame in ("camera_optical", "link5", "T7_vertical_propeller"):
        expected = np.linalg.inv(poses[root]) @ poses[frame]
        assert np.abs(robot.get_transform(frame, root) - expected).max() < 1e-9


def test_joint_states_hold_angles_rates_and_torques(run_dir, messages):
    columns, table = _csv(run_dir)
    model = load_vehicle("aiauv")
    i = len(table) // 2
    js = messages["/joint_states"][i][1]
    named = dict(zip(js.name, zip(js.position, js.velocity, js.effort)))
    for j, joint in enumerate(model.description.joints):
        assert named[joint.name] == (table[i, columns.index(f"theta_{j + 1}_rad")],
                                     table[i, columns.index(f"theta_dot_{j + 1}_rad_s")],
                                     table[i, columns.index(f"joint_torque_{j + 1}_Nm")])
    thrust = messages["/thrusters/force"][i][1]
    assert [d.label for d in thrust.layout.dim] == ["thruster"]
    assert np.array_equal(thrust.data, table[i, [columns.index(f"thrust_{k + 1}_N") for k in range(7)]])
    for th in model.description.thrusters:
        position, velocity, effort = named[th.name]
        assert position == 0.0 and velocity == 0.0 and np.isnan(effort)


def test_features_set_tasks_and_environment(run_dir, messages):
    columns, table = _csv(run_dir)
    scene = json.loads((run_dir / "scene.json").read_text())
    i = len(table) - 1
    features = messages["/camera/features"][i][1]
    assert [(d.label, d.size, d.stride) for d in features.layout.dim] == [("feature", 4, 8), ("xy", 2, 2)]
    expected = [table[i, columns.index(f"feature_{uv}_{k}")] for k in range(1, 5) for uv in "uv"]
    assert np.array_equal(features.data, expected)
    assert np.array_equal(messages["/camera/features/desired"][0][1].data, scene["p_star"])
    assert messages["/set_tasks/obstacle/distance_m"][i][1].data == table[i, columns.index("obstacle_distance_m")]
    assert messages["/set_tasks/obstacle/active"][i][1].data == bool(table[i, columns.index("obstacle_task_active")])
    markers = messages["/environment/markers"][0][1].markers
    assert {m.ns for m in markers} == {"bodies", "station", "targets"}
    assert all(m.header.frame_id == WORLD_FRAME for m in markers)
    obstacle = next(b for b in scene["bodies"] if b["name"] == "obstacle")
    sphere = next(m for m in markers if m.ns == "bodies" and m.type == 2)  # SPHERE: the obstacle
    p = sphere.pose.position
    assert np.allclose([p.x, p.y, p.z], R_ENU_NED @ obstacle["position_m"]) and sphere.scale.x == 0.6
    path = messages["/base_path"][0][1]
    assert len(path.poses) == len(table) and path.header.frame_id == WORLD_FRAME


def test_decimation_keeps_every_nth_row_and_the_last(run_dir, tmp_path):
    rows = exported_rows(100, 7)
    assert rows[0] == 0 and rows[-1] == 99 and np.all(np.diff(rows)[:-1] == 7)
    report = write_ros2_bag(run_dir, tmp_path / "bag", decimate=7, layout=False)
    n = len(_csv(run_dir)[1])
    assert report.counts["/tf"] == len(exported_rows(n, 7)) == report.rows and report.layout is None


def test_the_command_writes_a_bag_and_says_input_errors_in_one_line(run_dir, tmp_path, capsys):
    out = tmp_path / "cli_bag"
    assert main(["export", str(run_dir), "--ros2-bag", str(out), "--decimate", "10"]) == 0
    assert "uvms export: wrote" in capsys.readouterr().out and (out / "metadata.yaml").is_file()
    for argv, field in ((["export", str(run_dir), "--ros2-bag", str(out)], "--ros2-bag"),
                        (["export", str(tmp_path), "--ros2-bag", str(tmp_path / "b2")], "RUN_DIR"),
                        (["export", str(run_dir), "--ros2-bag", str(tmp_path / "b3"), "--decimate", "0"],
                         "--decimate")):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and field in err
    assert main(["export", str(run_dir), "--ros2-bag", str(out), "--force"]) == 0  # replaces the earlier bag
    with pytest.raises(ConfigError, match="--ros2-bag"):
        check_bag_target(out)


def test_dock_writes_the_bag_at_the_end_of_the_run(tmp_path, capsys):
    """``uvms dock --ros2-bag OUT``: the run folder, then its bag, as ``uvms export`` writes it."""
    run_dir, out = tmp_path / "run", tmp_path / "bag"
    assert main(["dock", "--out", str(run_dir), "--quiet", "--figure-workers", "0", "--set",
                 "simulation.duration_s=0.2", "--ros2-bag", str(out)]) == 0
    assert "uvms dock: wrote" in capsys.readouterr().out
    assert (run_dir / "summary.json").is_file() and (out / "metadata.yaml").is_file()
    from rosbags.highlevel import AnyReader

    with AnyReader([out]) as reader:
        joint_states = [c for c in reader.connections if c.topic == "/joint_states"]
        assert sum(1 for _ in reader.messages(connections=joint_states)) == 20  # one per logged period


def test_a_rendered_docking_run_puts_its_frames_and_detections_in_the_bag(tmp_path):
    """``uvms dock`` with the rendered camera and ``--ros2-bag``: the PNGs it saved are the bag's compressed
    images, at their capture times; the detected features are the log's."""
    pytest.importorskip("cv2")
    run_dir, out = tmp_path / "run", tmp_path / "bag"
    assert main(["dock", "--out", str(run_dir), "--quiet", "--figure-workers", "0", "--set",
                 "simulation.duration_s=1.2", "--set", 'camera.model="rendered"', "--set", "camera.frames_every_s=0.5",
                 "--ros2-bag", str(out)]) == 0
    msgs = _read_all(out)
    with open(run_dir / "camera" / "frames.csv", newline="") as f:
        frames = list(csv.DictReader(f))
    assert [float(r["t_s"]) for r in frames] == [0.0, 0.5, 1.0]
    images = msgs["/camera/image/compressed"]
    assert [t for t, _ in images] == [EPOCH_NS + round(float(r["t_s"]) * 1e9) for r in frames]
    for (_, image), r in zip(images, frames):
        assert bytes(image.data) == (run_dir / "camera" / r["file"]).read_bytes()
    columns, table = _csv(run_dir)
    detected = msgs["/camera/features/detected"]
    expected = table[:, [columns.index(f"detected_{uv}_{k}") for k in range(1, 5) for uv in "uv"]]
    assert len(detected) == len(table) and np.isfinite(expected).all()
    assert np.array_equal(np.array([m.data for _, m in detected]), expected)


def test_a_missing_rosbags_names_the_extra(monkeypatch):
    import sys

    from uvms.export import ros

    ros.rosbags.cache_clear()
    monkeypatch.setitem(sys.modules, "rosbags.rosbag2", None)
    try:
        with pytest.raises(ConfigError, match=r"uvms\[ros\]"):
            ros.rosbags()
    finally:
        ros.rosbags.cache_clear()


# --- a synthetic folder: a rendered camera, detected features, contact vectors, the observer ------------------------
def _png(rgb: tuple[int, int, int]) -> bytes:
    from PIL import Image

    buffer = io.BytesIO()
    Image.new("RGB", (64, 48), rgb).save(buffer, format="PNG")
    return buffer.getvalue()


@pytest.fixture(scope="module")
def synthetic(run_dir, tmp_path_factory):
    """A copy of the run with columns a rendered camera and a richer contact log add, and three camera frames."""
    folder = tmp_path_factory.mktemp("synthetic")
    for name in ("config.resolved.toml", "scene.json", "summary.json"):
        shutil.copy(run_dir / name, folder / name)
    columns, table = _csv(run_dir)
    n = len(table)
    extra = {}
    for k in range(1, 5):
        for uv in "uv":
            detected = table[:, columns.index(f"feature_{uv}_{k}")] + 1e-3
            detected[k::5] = np.nan  # a marker missed now and then
            extra[f"detected_{uv}_{k}"] = detected
    force = np.column_stack([np.linspace(0, 3, n), np.full(n, -2.0), np.linspace(1, 0, n)])
    point = np.column_stack([table[:, columns.index(c)] + d for c, d in (("base_x_m", 0.5), ("base_y_m", 0.1),
                                                                          ("base_z_m", -0.2))])
    for a, i in zip("xyz", range(3)):
        extra[f"station_contact_f{a}_N"] = force[:, i]
        extra[f"station_contact_{a}_m"] = point[:, i]
    for i, c in enumerate(("fx_N", "fy_N", "fz_N", "mx_Nm", "my_Nm", "mz_Nm")):
        extra[f"tau_ext_{c}"] = np.full(n, float(i + 1))
    keep = [i for i, c in enumerate(columns) if c not in extra]  # (the run's own station contact: replaced)
    columns, table = [columns[i] for i in keep], table[:, keep]
    with open(folder / "trajectory.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(columns + list(extra))
        for r in range(n):
            writer.writerow([repr(float(v)) for v in table[r]] + [repr(float(c[r])) for c in extra.values()])
    (folder / "camera").mkdir()
    t = table[:, columns.index("t_s")]
    frames = [(float(t[0]), "frame_0000.png", (255, 0, 0)), (float(t[n // 2]), "frame_0001.png", (0, 255, 0)),
              (float(t[-1]) + 0.05, "frame_0002.png", (0, 0, 255))]  # the last one after the log's end
    with open(folder / "camera" / "frames.csv", "w", newline="") as f:
        f.write("t_s,file\n" + "".join(f"{ts!r},{name}\n" for ts, name, _ in frames))
    for _, name, rgb in frames:
        (folder / "camera" / name).write_bytes(_png(rgb))
    out = tmp_path_factory.mktemp("synthetic_bag") / "bag"
    report = write_ros2_bag(folder, out)
    return SimpleNamespace(folder=folder, out=out, report=report, frames=frames, extra=extra, force=force,
                           point=point)


def test_a_rendered_camera_gives_compressed_images_with_camera_info(synthetic):
    folder, report, frames = synthetic.folder, synthetic.report, synthetic.frames
    msgs = _read_all(synthetic.out)
    scene = json.loads((folder / "scene.json").read_text())
    images, infos = msgs["/camera/image/compressed"], msgs["/camera/camera_info"]
    assert len(images) == len(infos) == len(frames)
    for (t, image), (t_info, info), (ts, name, _) in zip(images, infos, frames):
        assert t == t_info == EPOCH_NS + round(ts * 1e9)
        assert image.format == "png" and bytes(image.data) == (folder / "camera" / name).read_bytes()
        assert image.header.frame_id == info.header.frame_id == "camera_optical"
        cam = scene["camera"]
        assert np.array_equal(info.k, [cam["fx_px"], 0, cam["cx_px"], 0, cam["fy_px"], cam["cy_px"], 0, 0, 1])
        assert (info.width, info.height) == (cam["width_px"], cam["height_px"])
    overlays = msgs["/camera/features/image_markers"]
    assert [(m.ns, t) for t, m in overlays] == [(ns, t) for t, _ in images for ns in ("ideal", "detected")]
    columns, table = _csv(folder)
    cam = scene["camera"]
    _, ideal = overlays[2]  # the frame in mid-run: the features of the row at or before it
    row = int(np.searchsorted(table[:, 0], frames[1][0], side="right")) - 1
    u = table[row, [columns.index(f"feature_u_{k}") for k in range(1, 5)]]
    assert np.allclose([p.x for p in ideal.points], cam["fx_px"] * u + cam["cx_px"])
    from mcap.reader import make_reader

    with open(report.mcap, "rb") as f:
        times = [m.log_time for _, _, m in make_reader(f).iter_messages(log_time_order=False)]
    assert np.all(np.diff(times) >= 0)


def test_detected_features_keep_their_gaps(synthetic):
    msgs = _read_all(synthetic.out)
    detected = msgs["/camera/features/detected"]
    extra = synthetic.extra
    assert len(detected) == synthetic.report.rows
    for i in (0, 1, 7):
        expected = [extra[f"detected_{uv}_{k}"][i] for k in range(1, 5) for uv in "uv"]
        assert np.array_equal(detected[i][1].data, expected, equal_nan=True)


def test_contact_vectors_give_a_wrench_on_the_base(synthetic):
    msgs = _read_all(synthetic.out)
    columns, table = _csv(synthetic.folder)
    force, point = synthetic.force, synthetic.point
    i = len(table) // 3
    q = table[i, [columns.index(c) for c in ("base_qw", "base_qx", "base_qy", "base_qz")]]
    p_base = table[i, [columns.index(c) for c in ("base_x_m", "base_y_m", "base_z_m")]]
    R_ned_base = quat_to_rotation(q)
    f = R_FRD_FLU @ R_ned_base.T @ force[i]
    r = R_FRD_FLU @ R_ned_base.T @ (point[i] - p_base)
    w = msgs["/contact/station/wrench"][i][1]
    assert w.header.frame_id == BASE_FRAME
    got_f = [w.wrench.force.x, w.wrench.force.y, w.wrench.force.z]
    got_m = [w.wrench.torque.x, w.wrench.torque.y, w.wrench.torque.z]
    assert np.allclose(got_f, f, atol=1e-12) and np.allclose(got_m, np.cross(r, f), atol=1e-12)
    observer = msgs["/observer/wrench"][i][1].wrench
    assert [observer.force.x, observer.force.y, observer.force.z] == [1.0, -2.0, -3.0]  # FRD → FLU
    # nothing touches the obstacle: its logged force is 0 and its centre of pressure NaN, its wrench 0
    untouched = [m.wrench for _, m in msgs["/contact/obstacle/wrench"]]
    assert untouched and all([v.force.x, v.force.y, v.force.z, v.torque.x, v.torque.y, v.torque.z] == [0.0] * 6
                             for v in untouched)


def test_the_foxglove_layout_plots_topics_of_the_bag(bag, synthetic, run_dir):
    for folder, report in ((run_dir, bag[1]), (synthetic.folder, synthetic.report)):
        layout = json.loads(report.layout.read_text())
        assert report.layout == folder / "foxglove_layout.json"
        config = layout["configById"]
        scene = config["3D!scene"]
        assert scene["followTf"] == WORLD_FRAME
        assert set(scene["topics"]) == {"/environment/markers", "/base_path", "/camera_path"}
        paths = [s["value"] for panel in config.values() for s in panel.get("paths", [])]
        assert paths and {p.split(".")[0] for p in paths} <= set(report.counts)
        assert {"Plot!feature_error", "Plot!thrust", "Plot!set_tasks"} <= set(config)
        labels = [s["label"] for s in config["Plot!thrust"]["paths"]]
        assert labels == [t.name for t in load_vehicle("aiauv").description.thrusters]

        def ids(node):
            return [node] if isinstance(node, str) else ids(node["first"]) + ids(node["second"])

        assert sorted(ids(layout["layout"])) == sorted(config)
    assert "Image!camera" in json.loads(synthetic.report.layout.read_text())["configById"]


def test_every_type_of_the_bag_is_the_same_in_humble_and_jazzy(synthetic):
    """One bag for both distros: each type's definition hash (RIHS01) is Humble's and Jazzy's alike, and is the one
    the metadata records."""
    import yaml
    from rosbags.typesys import Stores, get_typestore

    humble, jazzy = get_typestore(Stores.ROS2_HUMBLE), get_typestore(Stores.ROS2_JAZZY)
    info = yaml.safe_load((synthetic.out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    types = {e["topic_metadata"]["type"]: e["topic_metadata"]["type_description_hash"]
             for e in info["topics_with_message_count"]}
    assert len(types) >= 14
    for msgtype, recorded in types.items():
        assert humble.hash_rihs01(msgtype) == jazzy.hash_rihs01(msgtype) == recorded, msgtype
