"""A Foxglove layout for a run's ROS 2 bag: ``foxglove_layout.json`` in the run folder (Foxglove: Layouts →
Import from file), with panels for the topics the bag has.

* a 3D panel in the ``world`` frame (ENU, z up): the robot from ``/robot_description`` placed by ``/tf``, the
  environment (``/environment/markers``) and the paths of the base and the camera;
* plots: the feature error ‖p − p*‖, the thrusts (one series per thruster, named), the set tasks' distances and
  whether each is active; the contact forces, when the log has contact;
* the camera's image (``/camera/image/compressed``), when the run has rendered frames.

The file is Foxglove's layout format (``configById``, ``layout`` a split tree of panel ids); every panel sets only
what it needs and Foxglove fills in its defaults.
"""

from __future__ import annotations

import json
from pathlib import Path

from uvms.atomic import write_text_atomic
from uvms.export.robot import WORLD_FRAME
from uvms.model.vehicle import VehicleModel

LAYOUT_NAME = "foxglove_layout.json"
_TIME = "receiveTime"  # the bag's log time, which is every message's stamp


def _series(path: str, label: str) -> dict:
    return {"value": path, "enabled": True, "timestampMethod": _TIME, "label": label}


def _plot(title: str, series: list[dict], y_label: str = "") -> dict:
    return {"title": title, "paths": series, "showLegend": True, "legendDisplay": "floating", "isSynced": True,
            "xAxisVal": "timestamp", "showXAxisLabels": True, "showYAxisLabels": True,
            **({"yAxisLabel": y_label} if y_label else {})}


def _split(ids: list, direction: str):
    """Panels side by side (``row``) or stacked (``column``), in equal shares."""
    if len(ids) == 1:
        return ids[0]
    return {"direction": direction, "first": ids[0], "second": _split(ids[1:], direction),
            "splitPercentage": 100.0 / len(ids)}


def layout(topic_names: set[str], thruster_names: list[str]) -> dict:
    """The layout for a bag with these topics (a set of names) and thrusters (in the order of
    ``/thrusters/force``)."""
    scene_topics = {name: {"visible": True} for name in ("/environment/markers", "/base_path", "/camera_path")
                    if name in topic_names}
    for name, color in (("/base_path", "#ff9f1c"), ("/camera_path", "#2ec4b6")):
        if name in scene_topics:
            scene_topics[name].update({"type": "line", "lineWidth": 0.02, "gradient": [color, color]})
    config = {"3D!scene": {"followTf": WORLD_FRAME, "followMode": "follow-none", "topics": scene_topics,
                           "scene": {"transforms": {"showLabel": False, "axisScale": 0.3}}}}
    plots = []
    if "/camera/feature_error" in topic_names:
        config["Plot!feature_error"] = _plot("feature error ‖p − p*‖", [
            _series("/camera/feature_error.data", "‖p − p*‖")], "normalized")
        plots.append("Plot!feature_error")
    if "/thrusters/force" in topic_names:
        config["Plot!thrust"] = _plot("thrust [N]", [
            _series(f"/thrusters/force.data[{i}]", name) for i, name in enumerate(thruster_names)], "N")
        plots.append("Plot!thrust")
    tasks = sorted(n for n in topic_names if n.startswith("/set_tasks/") and n.count("/") == 3)
    if tasks:
        config["Plot!set_tasks"] = _plot("set tasks", [
            _series(f"{n}.data", n[len("/set_tasks/"):]) for n in tasks], "m, active 0/1")
        plots.append("Plot!set_tasks")
    forces = sorted(n for n in topic_names if n.startswith("/contact/") and n.endswith("/force_N"))
    if forces:
        config["Plot!contact"] = _plot("contact force [N]", [
            _series(f"{n}.data", n.split("/")[2]) for n in forces], "N")
        plots.append("Plot!contact")
    left = ["3D!scene"]
    if "/camera/image/compressed" in topic_names:
        config["Image!camera"] = {"imageMode": {
            "imageTopic": "/camera/image/compressed", "calibrationTopic": "/camera/camera_info",
            "annotations": {"/camera/features/image_markers": {"visible": True}}}}
        left.append("Image!camera")
    tree = _split(left, "column")
    if plots:
        tree = {"direction": "row", "first": tree, "second": _split(plots, "column"), "splitPercentage": 60.0}
    return {"configById": config, "globalVariables": {}, "userNodes": {}, "playbackConfig": {"speed": 1.0},
            "layout": tree}


def write_layout(run, model: VehicleModel, topics, path: str | Path) -> Path:
    """Write :func:`layout` for the bag's ``topics`` (objects with a ``name``) to ``path``."""
    names = {t.name for t in topics}
    text = json.dumps(layout(names, [t.name for t in model.description.thrusters]), indent=2, ensure_ascii=False)
    return write_text_atomic(path, text + "\n")
