"""uvms.viz.replay: the data of the replay page, without a browser (tests/viz/test_replay_browser.py loads it).

The page's frames must agree with ``trajectory.csv`` within float32 rounding; the page must carry everything it
shows (no reference to another file, the viewer inlined with its licence); a failed two-row run and a run without
obstacle still get a page; the hooks for environment bodies and contact forces draw what a scene or a log adds.
"""

from __future__ import annotations

import csv
import json
import re

import numpy as np
import pytest

from uvms.scenarios import load_scenario, run_scenario, simulate
from uvms.sim.trajectory import Trajectory
from uvms.viz import load_run_folder
from uvms.viz.context import FigureContext
from uvms.viz.replay import FPS, REPLAY_NAME, frame_rows, read_replay, replay_data, replay_html


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """A real 15 s docking run folder (the obstacle task activates at about 11 s), without the PNG figures."""
    out = tmp_path_factory.mktemp("run")
    result = run_scenario(load_scenario(overrides=["simulation.duration_s=15"]), out, figures=False)
    assert result.summary["status"] == "ok"
    assert result.summary["figures"] == {"replay": [str(out / REPLAY_NAME)]}
    return out


@pytest.fixture(scope="module")
def page(folder):
    return read_replay(folder / REPLAY_NAME)


def _csv(folder) -> tuple[list[str], np.ndarray]:
    with open(folder / "trajectory.csv", newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


def test_frames_round_trip_with_the_trajectory_csv(folder, page):
    columns, table = _csv(folder)
    A = page["arrays"]
    rows = A["row"].astype(int)
    assert len(rows) == page["n_frames"] == int(14.99 * FPS) + 1 and page["n_rows"] == len(table)
    assert rows[0] == 0 and rows[-1] == len(table) - 1 and np.all(np.diff(rows) > 0)
    col = {c: i for i, c in enumerate(columns)}
    sample = np.arange(0, len(rows), 37)
    for k in sample:
        r = table[rows[k]]
        expected = {"t_s": [r[col["t_s"]]],
                    "base_m": [r[col[f"base_{a}_m"]] for a in "xyz"],
                    "camera_m": [r[col[f"camera_{a}_m"]] for a in "xyz"],
                    "features": [r[col[f"feature_{uv}_{i}"]] for i in range(1, 5) for uv in "uv"],
                    "obstacle_distance_m": [r[col["obstacle_distance_m"]]],
                    "obstacle_task_active": [r[col["obstacle_task_active"]]]}
        for name, values in expected.items():
            got = np.atleast_1d(A[name][k]).ravel()
            # float32 rounding of the same number: equal once the CSV value is rounded to float32 too
            np.testing.assert_array_equal(got, np.float32(values), err_msg=f"{name} at frame {k} (row {rows[k]})")
    # the base link's frame origin is the base position
    np.testing.assert_allclose(A["link_pose"][:, 0, :3], A["base_m"], rtol=0, atol=1e-6)
    quaternion_norms = np.linalg.norm(A["link_pose"][:, :, 3:], axis=-1)
    np.testing.assert_allclose(quaternion_norms, 1.0, atol=1e-6)


def test_the_frames_are_about_30_a_second_and_capped():
    t = np.arange(10_001) * 0.01
    rows = frame_rows(len(t), t[0], t[-1])
    assert len(rows) == 3001 and np.allclose(np.diff(t[rows]), 1 / 30, atol=0.01)  # (to a 10 ms row)
    assert len(frame_rows(len(t), t[0], t[-1], max_frames=500)) == 500
    assert len(frame_rows(1, 0.0, 0.0)) == 1 and len(frame_rows(0, 0.0, 0.0)) == 0


def test_a_long_log_is_read_only_at_the_frames(monkeypatch):
    """A Trajectory gives the page only the rows of its frames (memory bounded by MAX_FRAMES)."""
    traj = Trajectory(["t_s", "base_x_m", "base_y_m", "base_z_m"])
    traj.extend(np.column_stack([np.arange(100_000) * 0.01, np.arange(100_000), np.zeros((100_000, 2))]))
    monkeypatch.setattr(Trajectory, "array", lambda self: pytest.fail("the whole log was read"))
    data = read_replay(replay_html(traj, FigureContext(p_star=np.zeros(8))))
    rows = data["arrays"]["row"]
    assert len(rows) == 5400 and rows[-1] == 99_999
    np.testing.assert_array_equal(data["arrays"]["base_m"][:, 0], rows.astype(np.float32))


def test_the_page_carries_everything_it_shows(folder):
    html = (folder / REPLAY_NAME).read_text(encoding="utf-8")
    references = re.findall(r"<(?:script|link|img|iframe)\b[^>]*\b(?:src|href)\s*=\s*[\"']([^\"']*)", html)
    assert all(ref.startswith("data:") for ref in references), f"references to other files: {references}"
    assert html.count("<script") == 3  # the data, the viewer (meshcat), the page's own script
    assert "MeshCat.Viewer" in html and "Copyright 2010-2021 Three.js Authors" not in html  # (licences are files)
    from importlib import resources

    web = resources.files("uvms.viz") / "web"
    assert "MIT License" in (web / "meshcat.LICENSE.txt").read_text()
    assert json.loads((web / "meshcat.THIRD_PARTY_LICENSES.json").read_text())


def test_the_scene_and_the_series(page):
    scene = page["scene"]
    assert scene["status"] == "ok" and len(scene["markers_world_m"]) == 4 and scene["station"] is not None
    assert [b["name"] for b in scene["bodies"]] == ["obstacle", "station", "seabed"]
    assert scene["bodies"][0]["d_min_m"] > 0.3
    assert [t["name"] for t in page["set_tasks"]] == ["obstacle"]
    titles = [s["title"] for s in page["series"]]
    assert titles[:2] == ["feature error ‖p − p*‖", "obstacle distance"]
    assert {"thruster forces", "joint angles", "hull clearance", "contact forces"} <= set(titles)
    vehicle = page["vehicle"]
    assert len(vehicle["links"]) == 9 and {s["shape"] for s in vehicle["shapes"]} == {"capsule"}
    assert vehicle["camera"]["link"] == 8


def test_a_failed_run_and_a_run_without_obstacle_get_a_page():
    failed = simulate(load_scenario(overrides=["simulation.duration_s=3", "simulation.max_rate_rad_s=0.06"]))
    assert failed.status == "failed" and len(failed.trajectory) == 2
    data = read_replay(replay_html(failed))
    assert data["n_frames"] == 1 and data["scene"]["status"] == "failed" and data["scene"]["reason"]
    free = simulate(load_scenario(overrides=["simulation.duration_s=1", "obstacle.enabled=false"]))
    data = read_replay(replay_html(free))
    assert [b["name"] for b in data["scene"]["bodies"]] == ["station", "seabed"] and data["set_tasks"] == []
    assert data["series"][0]["title"] == "feature error ‖p − p*‖"


def test_environment_bodies_and_contact_when_there_are_some(folder):
    """The hooks of uvms.viz.replay: scene["bodies"] as the scenarios write them (issue 13: the station, the
    obstacle and a seabed as bodies), contact columns of the log, and a force arrow's columns."""
    traj, ctx = load_run_folder(folder)
    contact = re.compile(r".+_(clearance_m|contact_force_N|contact_f[xyz]_N|contact_[xyz]_m)$")
    keep = [i for i, c in enumerate(traj.columns) if not contact.match(c)]
    plain_log = Trajectory([traj.columns[i] for i in keep])
    plain_log.extend(traj.array()[:, keep])
    traj = plain_log
    extra = ["seabed_clearance_m", "seabed_contact_force_N", "seabed_contact_x_m", "seabed_contact_y_m",
             "seabed_contact_z_m", "seabed_contact_fx_N", "seabed_contact_fy_N", "seabed_contact_fz_N"]
    with_contact = Trajectory(list(traj.columns) + extra)
    n = len(traj)
    force = np.linspace(0.0, 10.0, n)
    with_contact.extend(np.column_stack([traj.array(), np.linspace(1.0, 0.0, n), force, np.full((n, 3), 0.5),
                                         np.zeros((n, 2)), -force]))
    scene = json.loads((folder / "scene.json").read_text())
    scene["bodies"] = [
        {"name": "station", "shape": "box", "position_m": [-3.1, 1.876, 0.0], "rotation": np.eye(3).tolist(),
         "half_extents_m": [0.1, 0.5, 0.5]},
        {"name": "obstacle", "shape": "sphere", "position_m": scene["obstacle"]["center_m"],
         "rotation": np.eye(3).tolist(), "radius_m": 0.3},
        {"name": "seabed", "shape": "plane", "position_m": [0.0, 0.0, 2.5],
         "rotation": [[1, 0, 0], [0, -1, 0], [0, 0, -1]]},
        {"name": "receptacle", "shape": "cone", "position_m": [-3.0, 1.876, 0.0], "rotation": np.eye(3).tolist(),
         "seat_radius_m": 0.05, "mouth_radius_m": 0.25, "depth_m": 0.3, "wall_thickness_m": 0.01}]
    ctx = FigureContext.from_scene(scene, plant=ctx.plant)
    data = read_replay(replay_html(with_contact, ctx))
    bodies = data["scene"]["bodies"]
    assert [b["name"] for b in bodies] == ["station", "obstacle", "seabed", "receptacle"]  # no second obstacle
    assert bodies[1]["d_min_m"] == pytest.approx(scene["obstacle"]["d_min_m"])  # its d_min sphere
    assert data["scene"]["contacts"] == ["seabed"]
    arrows = data["arrays"]["contact_seabed"]
    assert arrows.shape == (data["n_frames"], 6) and arrows[-1, 5] == pytest.approx(-10.0)
    titles = {s["title"]: s for s in data["series"]}
    assert titles["hull clearance"]["labels"] == ["seabed"] and titles["contact forces"]["labels"] == ["seabed"]
    assert titles["contact forces"]["arrays"] != titles["hull clearance"]["arrays"]
    assert data["arrays"]["series_seabed_contact_force_N"][-1] == pytest.approx(10.0)
    # without such columns and bodies: nothing drawn, nothing fails
    plain = replay_data(traj, FigureContext.from_scene(json.loads((folder / "scene.json").read_text()),
                                                       plant=ctx.plant))
    assert plain["scene"]["contacts"] == []
    assert [b["name"] for b in plain["scene"]["bodies"]] == ["obstacle", "station", "seabed"]
