"""uvms.viz: the paper's Figs. 3-7, the 3-D view and the GIF, drawn from real (short) docking runs.

Checks that every figure function returns a Figure with the expected axes, that the plotted lines carry the
logged columns (not a reprocessed copy), that the files written are valid PNG/PDF/GIF, and that a run without
an obstacle and a failed two-row run still get their figures. Figures use the Figure API (no pyplot), so no
backend is ever selected; MPLBACKEND=Agg is set anyway for anything that would.
"""

from __future__ import annotations

import io
import math
import sys

import matplotlib
import numpy as np
import pytest
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d import Axes3D
from mpl_toolkits.mplot3d.art3d import Line3DCollection
from PIL import Image

from uvms.scenarios import load_scenario, packaged_path, simulate, write_run_folder
from uvms.sim.trajectory import Trajectory
from uvms.viz import (FIGURES, FigureContext, fig3_feature_error, fig4_image_features, fig5_obstacle,
                      fig6_actuators, fig7_joint_angles, load_run_folder, trajectory_3d, write_animation,
                      write_figures)
from uvms.viz.animation import frame_rows
from uvms.viz.scene import link_segments, snapshot_rows

MAGIC = {"png": b"\x89PNG\r\n\x1a\n", "pdf": b"%PDF-", "gif": (b"GIF89a", b"GIF87a")}
FIGURE_NAMES = ["fig3_feature_error", "fig4_image_features", "fig5_obstacle", "fig6_actuators",
                "fig7_joint_angles", "trajectory_3d"]


@pytest.fixture(autouse=True)
def _agg_backend(monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")


@pytest.fixture(scope="module")
def run():
    """A real 3 s docking run with the obstacle (d_min estimated)."""
    r = simulate(load_scenario(overrides=["simulation.duration_s=3"]))
    assert r.status == "ok" and len(r.trajectory) == 300
    return r


@pytest.fixture(scope="module")
def run_no_obstacle():
    r = simulate(load_scenario(overrides=["simulation.duration_s=3", "obstacle.enabled=false"]))
    assert r.status == "ok"
    return r


@pytest.fixture(scope="module")
def failed_run():
    """A run that fails (divergence check) after two control periods: two logged rows."""
    r = simulate(load_scenario(overrides=["simulation.duration_s=3", "simulation.max_rate_rad_s=0.06"]))
    assert r.status == "failed" and "DivergenceError" in r.reason
    assert len(r.trajectory) == 2
    return r


def _check_file(path: str, kind: str) -> None:
    with open(path, "rb") as f:
        head = f.read(8)
        f.seek(0, 2)
        size = f.tell()
    assert size > 500, f"{path} is nearly empty ({size} bytes)"
    assert head.startswith(MAGIC[kind]), f"{path} is not a {kind.upper()} file (starts with {head!r})"


def _line(ax, label: str):
    matches = [line for line in ax.get_lines() if line.get_label() == label]
    labels = [ln.get_label() for ln in ax.get_lines()]
    assert len(matches) == 1, f"no single line labelled {label!r}: {labels}"
    return matches[0]


# --- write_figures ----------------------------------------------------------------------------------------
def test_write_figures_writes_valid_files(run, tmp_path):
    backend = matplotlib.rcParams["backend"]
    pyplot_before = "matplotlib.pyplot" in sys.modules
    out = write_figures(run, tmp_path, animation=True, formats=("png", "pdf"), max_frames=60)  # 300 → 60 frames
    assert list(out) == FIGURE_NAMES + ["animation"]
    for name in FIGURE_NAMES:
        assert out[name] == [str(tmp_path / f"{name}.png"), str(tmp_path / f"{name}.pdf")]
        _check_file(out[name][0], "png")
        _check_file(out[name][1], "pdf")
        with Image.open(out[name][0]) as im:
            assert im.width > 400 and im.height > 300
    _check_file(out["animation"][0], "gif")
    with Image.open(out["animation"][0]) as gif:
        assert gif.n_frames == 60
        assert abs(gif.info["duration"] - 1000 / 12) <= 10  # GIF delays are whole centiseconds
    assert matplotlib.rcParams["backend"] == backend  # the caller's backend is untouched
    assert ("matplotlib.pyplot" in sys.modules) == pyplot_before  # uvms.viz never imports pyplot


def test_write_figures_writes_png_only_by_default(run, tmp_path):
    out = write_figures(run, tmp_path, names=("fig7_joint_angles",))
    assert out == {"fig7_joint_angles": [str(tmp_path / "fig7_joint_angles.png")]}


def test_write_figures_without_obstacle(run_no_obstacle, tmp_path):
    out = write_figures(run_no_obstacle, tmp_path, animation=True, formats=("png", "pdf"), max_frames=8)
    for name in FIGURE_NAMES:
        _check_file(out[name][0], "png")
        _check_file(out[name][1], "pdf")
    with Image.open(out["animation"][0]) as gif:
        assert gif.n_frames == 8
    fig = fig5_obstacle(run_no_obstacle)
    top = fig.axes[0]
    assert [t.get_text() for t in top.texts] == ["obstacle disabled"]
    assert top.get_lines() == []  # neither σ_obs (all NaN) nor d_r, d_min
    fig3d = trajectory_3d(run_no_obstacle)
    labels = [t.get_text() for t in fig3d.axes[0].get_legend().get_texts()]
    assert not any("obstacle" in label or "d_" in label for label in labels)


def test_write_figures_for_a_failed_two_row_run(failed_run, tmp_path):
    out = write_figures(failed_run, tmp_path, animation=True)
    for name in FIGURE_NAMES:
        _check_file(out[name][0], "png")
    _check_file(out["animation"][0], "gif")
    with Image.open(out["animation"][0]) as gif:
        assert gif.n_frames == 2
    notes = [t.get_text() for t in fig3_feature_error(failed_run).texts]
    assert any(note.startswith("run failed: DivergenceError") for note in notes)


def test_run_folder_gets_figures_and_can_be_redrawn(failed_run, tmp_path):
    summary = write_run_folder(failed_run, tmp_path, view_3d=True)
    assert "figures_error" not in summary
    assert set(summary["figures"]) == set(FIGURE_NAMES) | {"replay"}
    traj, ctx = load_run_folder(tmp_path)
    assert len(traj) == 2 and ctx.status == "failed"
    assert ctx.d_min_m == pytest.approx(failed_run.scenario.d_min_m)
    np.testing.assert_array_equal(ctx.p_star, failed_run.scenario.p_star)
    out = write_figures(traj, tmp_path / "again", ctx=ctx, animation=False, formats=("png",))
    assert all(len(paths) == 1 for paths in out.values())


def test_write_figures_handles_tiny_logs(run, tmp_path):
    ctx = FigureContext.from_run(run)
    for n in (1, 0):
        traj = Trajectory(run.trajectory.columns)
        for row in run.trajectory.array()[:n]:
            traj.append(dict(zip(traj.columns, row)))
        out = write_figures(traj, tmp_path / str(n), ctx=ctx, animation=True, max_frames=5)
        assert set(out) == set(FIGURE_NAMES) | ({"animation"} if n else set())
        for paths in out.values():
            _check_file(paths[0], "gif" if paths[0].endswith(".gif") else "png")


def test_write_figures_with_a_minimal_context(run, tmp_path):
    """A context with only p* (no plant, no obstacle, default limits): every figure still draws."""
    ctx = FigureContext(p_star=run.scenario.p_star)
    out = write_figures(run.trajectory, tmp_path, ctx=ctx, animation=False, formats=("png",))
    assert set(out) == set(FIGURE_NAMES)
    for paths in out.values():
        _check_file(paths[0], "png")


# --- the figure functions -----------------------------------------------------------------------------------
def test_figures_return_detached_figures_with_expected_axes(run):
    expected = {"fig3_feature_error": 1, "fig4_image_features": 1, "fig5_obstacle": 3, "fig6_actuators": 2,
                "fig7_joint_angles": 1, "trajectory_3d": 1}
    for name, make in FIGURES.items():
        fig = make(run)
        assert isinstance(fig, Figure)
        assert len(fig.axes) == expected[name], name
        assert fig.canvas.manager is None  # not a pyplot figure: nothing to close, no window
        assert fig.get_suptitle() or name == "trajectory_3d"
    assert isinstance(trajectory_3d(run).axes[0], Axes3D)
    assert fig3_feature_error(run).get_suptitle().startswith("Fig. 3")


def test_trajectory_with_context_equals_run(run):
    ctx = FigureContext.from_run(run)
    a = fig3_feature_error(run).axes[0].get_lines()[0].get_ydata()
    b = fig3_feature_error(run.trajectory, ctx).axes[0].get_lines()[0].get_ydata()
    np.testing.assert_array_equal(a, b)
    with pytest.raises(TypeError, match="FigureContext"):
        fig3_feature_error(run.trajectory)


def test_context_from_run(run):
    ctx = FigureContext.from_run(run)
    s = run.scenario
    np.testing.assert_array_equal(ctx.p_star, s.p_star)
    assert (ctx.width_px, ctx.height_px, ctx.fx_px, ctx.cx_px) == (640, 480, s.camera.fx_px, s.camera.cx_px)
    assert ctx.obstacle_radius_m == s.config.obstacle.radius_m and ctx.d_min_m == s.d_min_m
    np.testing.assert_array_equal(ctx.obstacle_center_m, s.config.obstacle.center_m)
    np.testing.assert_array_equal(ctx.thrust_limits_N, np.full(7, 60.0))
    np.testing.assert_array_equal(ctx.joint_torque_limits_Nm, np.full(8, 20.0))
    np.testing.assert_array_equal(ctx.theta_C_rad, s.theta_C)
    assert ctx.markers_world_m.shape == (4, 3) and ctx.link_lengths_m.shape == (s.plant.n_bodies,)
    assert ctx.docking_feature_error == s.config.docking.feature_error
    assert not ctx.p_star.flags.writeable


def test_fig3_plots_the_logged_error_norm(run):
    ax = fig3_feature_error(run).axes[0]
    traj = run.trajectory
    line = _line(ax, r"$\|\mathbf{p}-\mathbf{p}^*\|$")
    np.testing.assert_array_equal(line.get_xdata(), traj["t_s"])
    np.testing.assert_array_equal(line.get_ydata(), traj["feature_error_norm"])
    assert ax.get_yscale() == "log"
    criterion = [ln for ln in ax.get_lines() if ln.get_label().startswith("docking criterion")]
    assert len(criterion) == 1 and criterion[0].get_linestyle() == "--"
    assert criterion[0].get_ydata()[0] == run.scenario.config.docking.feature_error
    assert fig3_feature_error(run, log_scale=False).axes[0].get_yscale() == "linear"


def test_fig4_plots_pixels_in_the_image_frame(run):
    ax = fig4_image_features(run).axes[0]
    traj, cam = run.trajectory, run.scenario.camera
    assert ax.get_xlim() == (0.0, 640.0)
    assert ax.get_ylim() == (480.0, 0.0)  # image v axis points down
    tracks = [ln for ln in ax.get_lines() if ln.get_linestyle() == "-"]
    assert len(tracks) == 4
    for i, line in enumerate(tracks):
        np.testing.assert_allclose(line.get_xdata(), cam.fx_px * traj[f"feature_u_{i + 1}"] + cam.cx_px)
        np.testing.assert_allclose(line.get_ydata(), cam.fy_px * traj[f"feature_v_{i + 1}"] + cam.cy_px)
        assert line.get_color() == "tab:blue"
    star = _line(ax, r"$\mathbf{p}^*$ (desired)")
    assert star.get_marker() == "x" and star.get_color() == "tab:red"
    np.testing.assert_allclose(star.get_xdata(), cam.fx_px * run.scenario.p_star[0::2] + cam.cx_px)
    np.testing.assert_allclose(star.get_ydata(), cam.fy_px * run.scenario.p_star[1::2] + cam.cy_px)
    start = _line(ax, "start")
    np.testing.assert_allclose(start.get_xdata(), [tracks[i].get_xdata()[0] for i in range(4)])


def test_fig5_obstacle_panels(run):
    fig = fig5_obstacle(run)
    top, middle, bottom = fig.axes
    traj = run.trajectory
    sigma = _line(top, r"$\sigma_\mathrm{obs}$")
    np.testing.assert_array_equal(sigma.get_ydata(), traj["obstacle_distance_m"])
    d_r = [ln for ln in top.get_lines() if ln.get_label().startswith("$d_r$")][0]
    d_min = [ln for ln in top.get_lines() if ln.get_label().startswith("$d_\\min$")][0]
    assert d_r.get_ydata()[0] == run.scenario.config.obstacle.radius_m and d_r.get_color() == "tab:green"
    assert d_min.get_ydata()[0] == pytest.approx(run.scenario.d_min_m) and d_min.get_color() == "tab:red"
    assert "safety limit" in d_r.get_label() and "set-based" in d_min.get_label()
    (k_line,) = middle.get_lines()
    np.testing.assert_array_equal(k_line.get_ydata(), traj["excluded_joint"])
    assert k_line.get_drawstyle() == "steps-post"
    (on_line,) = bottom.get_lines()
    np.testing.assert_array_equal(on_line.get_ydata(), traj["obstacle_task_active"])
    assert top.get_shared_x_axes().joined(top, bottom)
    assert "[s]" in bottom.get_xlabel() and "[m]" in top.get_ylabel()


def test_fig5_with_hull_tasks_draws_every_task_against_its_own_d_min():
    """docking-safety: one σ line per hull set task, its d_min dashed in the same colour, contact at 0 m, and the
    number of set tasks active (the joints given up) below."""
    run = simulate(load_scenario(packaged_path("docking-safety.toml"), ["simulation.duration_s=12"]))
    assert run.status == "ok"
    tasks = run.scenario.set_task_list
    assert len(tasks) >= 3
    fig = fig5_obstacle(run)
    top, middle, bottom = fig.axes
    traj = run.trajectory
    for task in tasks:
        line = _line(top, task.name)
        np.testing.assert_array_equal(line.get_ydata(), traj[f"{task.name}_distance_m"])
        bound = [ln for ln in top.get_lines() if ln.get_linestyle() == "--" and ln.get_color() == line.get_color()
                 and len(ln.get_ydata()) == 2]
        assert bound and bound[0].get_ydata()[0] == pytest.approx(run.scenario.d_min_by_task[task.name])
    assert _line(top, "contact (0 m)").get_ydata()[0] == 0.0
    (n_active,) = bottom.get_lines()
    expected = sum(traj[f"{task.name}_task_active"] for task in tasks)
    np.testing.assert_array_equal(n_active.get_ydata(), expected)
    assert expected.max() >= 2  # two tasks active at once in this run
    assert "hull clearance" in top.get_ylabel() and "hull clearances" in fig._suptitle.get_text()


def test_fig6_actuators_and_limits(run):
    top, bottom = fig6_actuators(run).axes
    traj = run.trajectory
    cases = ((top, "thrust", 7, "T", 60.0), (bottom, "joint_torque", 8, r"\tau", 20.0))
    for ax, prefix, n, sym, lim in cases:
        values = traj.group(prefix)
        for i in range(n):
            line = _line(ax, f"${sym}_{{{i + 1}}}$")
            np.testing.assert_array_equal(line.get_ydata(), values[:, i])
        limits = sorted(ln.get_ydata()[0] for ln in ax.get_lines() if ln.get_linestyle() == "--")
        assert limits == [-lim, lim]
        legend = [t.get_text() for t in ax.get_legend().get_texts()]
        assert legend[:n] == [f"${sym}_{{{i + 1}}}$" for i in range(n)]
    assert "[N]" in top.get_ylabel() and "[N m]" in bottom.get_ylabel()


def test_fig7_joint_angles_in_degrees_with_references(run):
    ax = fig7_joint_angles(run).axes[0]
    theta = run.trajectory.group("theta")
    assert theta.shape[1] == 8
    for i in range(8):
        line = _line(ax, f"$\\theta_{{{i + 1}}}$")
        np.testing.assert_allclose(line.get_ydata(), np.degrees(theta[:, i]))
        refs = [ln for ln in ax.get_lines() if ln.get_linestyle() == "--"
                and ln.get_color() == line.get_color() and len(ln.get_ydata()) == 2]
        assert [r.get_ydata()[0] for r in refs] == pytest.approx([math.degrees(run.scenario.theta_C[i])])
    assert "[deg]" in ax.get_ylabel()


def test_trajectory_3d_draws_the_vehicle_and_paths(run):
    fig = trajectory_3d(run, n_snapshots=6)
    ax = fig.axes[0]
    vehicles = [c for c in ax.collections if isinstance(c, Line3DCollection)
                and (c.get_gid() or "").startswith("vehicle_")]
    assert len(vehicles) == 6
    alphas = [c.get_alpha() for c in vehicles]
    assert alphas == sorted(alphas) and alphas[-1] == 1.0
    fig.savefig(io.BytesIO(), format="png")  # 3-D collections hold their projected segments after a draw
    assert all(len(c.get_segments()) == run.scenario.plant.n_bodies for c in vehicles)
    traj = run.trajectory
    base = ax.get_lines()
    xs = [ln for ln in base if len(ln.get_data_3d()[0]) == len(traj)]
    paths = {tuple(np.round(ln.get_data_3d()[0][:3], 12)) for ln in xs}
    assert tuple(np.round(traj["base_x_m"][:3], 12)) in paths
    assert tuple(np.round(traj["camera_x_m"][:3], 12)) in paths
    zlo, zhi = ax.get_zlim()
    assert zlo > zhi  # NED: z down, axis inverted
    assert len(ax.collections) > 6  # station face, obstacle wireframe and d_min surface as well


def test_link_segments_follow_the_chain(run):
    ctx = FigureContext.from_run(run)
    q = run.scenario.q0
    seg = link_segments(ctx, q)
    lengths = np.array([link.length_m for link in run.scenario.plant.description.links])
    assert seg.shape == (run.scenario.plant.n_bodies, 2, 3)
    np.testing.assert_allclose(seg[0, 0], q[0:3], atol=1e-12)  # the base starts at its frame origin
    np.testing.assert_allclose(np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1), lengths, rtol=1e-12)
    np.testing.assert_allclose(seg[1:, 0], seg[:-1, 1], atol=1e-12)  # each joint sits at its parent's end


def test_snapshot_and_frame_rows():
    rows = frame_rows(4500, 150)
    assert len(rows) == 150 and rows[0] == 0 and rows[-1] == 4499
    assert list(frame_rows(2, 150)) == [0, 1] and len(frame_rows(0, 150)) == 0


def test_snapshots_follow_the_path(run):
    from uvms.viz.context import Log

    rows = snapshot_rows(Log(run.trajectory), 6)
    assert rows[0] == 0 and rows[-1] == len(run.trajectory) - 1 and len(rows) == 6
    assert np.all(np.diff(rows) > 0)


def test_write_animation_frames(run, tmp_path):
    path = write_animation(run, tmp_path / "a.gif", fps=10, max_frames=12)
    _check_file(str(path), "gif")
    with Image.open(path) as gif:
        assert gif.n_frames == 12 and gif.info["duration"] == 100
        gif.seek(0)
        first = np.asarray(gif.convert("RGB")).copy()
        gif.seek(11)
        last = np.asarray(gif.convert("RGB"))
    assert first.shape == (352, 800, 3)
    assert np.abs(first.astype(int) - last).sum() > 0  # the vehicle and the markers move


def test_a_general_body_vehicle_is_drawn_by_its_collision_shapes():
    """The BlueROV2 Heavy with its Alpha 5: the hull box and the jaw box by their 12 edges, each arm link by its
    capsule's axis; every edge of the hull's box lies on that box at the vehicle's pose."""
    from uvms.model.vehicle import load_vehicle
    from uvms.spatial import rpy_to_quat

    plant = load_vehicle("bluerov2-heavy-alpha5")
    ctx = FigureContext(p_star=np.zeros(8), plant=plant)
    q = plant.neutral_configuration()
    q[0:3] = [1.0, -2.0, 3.0]
    q[3:7] = rpy_to_quat(0.1, -0.2, 0.7)
    q[7:] = np.radians([180.0, 60.0, 140.0, 90.0])
    seg = link_segments(ctx, q)
    shapes = plant.description.shapes
    boxes = [s for s in shapes if type(s.shape).__name__ == "Box"]
    capsules = [s for s in shapes if type(s.shape).__name__ == "Capsule"]
    assert seg.shape == (12 * len(boxes) + len(capsules), 2, 3)
    hull = next(s for s in shapes if s.name == "hull")
    from uvms.dynamics import link_poses

    T = link_poses(plant, q)[0]
    R, p = T[:3, :3] @ hull.rotation, T[:3, :3] @ hull.position_m + T[:3, 3]
    local = np.einsum("ji,mkj->mki", R, seg[:12] - p)  # the hull's edges in the box's frame
    h = np.array(hull.shape.half_extents_m)
    np.testing.assert_allclose(np.abs(local), np.broadcast_to(h, local.shape), atol=1e-12)
    lengths = np.sort(np.linalg.norm(seg[:12, 1] - seg[:12, 0], axis=1))
    np.testing.assert_allclose(lengths, np.sort(np.repeat(2.0 * h, 4)), atol=1e-12)


def test_box_corners_are_the_rotated_box():
    from uvms.spatial import quat_to_rotation, rpy_to_quat
    from uvms.viz.scene import BOX_EDGES, box_corners

    R = quat_to_rotation(rpy_to_quat(0.3, -0.5, 1.1))
    p, h = np.array([1.0, 2.0, 3.0]), np.array([0.1, 0.2, 0.4])
    corners = box_corners(R, p, h)
    np.testing.assert_allclose(np.abs((corners - p) @ R), np.broadcast_to(h, (8, 3)), atol=1e-12)
    lengths = sorted(np.linalg.norm(corners[a] - corners[b]) for a, b in BOX_EDGES)
    np.testing.assert_allclose(lengths, np.sort(np.repeat(2.0 * h, 4)), atol=1e-12)
