"""The packaged BlueROV2 Heavy + Reach Alpha 5: its numbers against their sources (von Benzon et al. 2022, the
Heavy's thruster layout, the T200 data at 16 V, the Alpha 5's datasheet), the arm below the bow hanging down,
the wrist camera along the tool axis, the Wu (2018) preset, the generator of its URDF, and ``uvms describe`` /
``uvms convert`` on it."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from uvms import dynamics as dyn
from uvms import load_vehicle
from uvms.actuators import actuator_matrix
from uvms.cli import main

ROOT = Path(__file__).resolve().parents[2]
NAME = "bluerov2-heavy-alpha5"


@pytest.fixture(scope="module")
def rov():
    return load_vehicle(NAME)


def test_structure(rov):
    assert rov.link_names == ("base_link", "arm_link1", "arm_link2", "arm_link3", "arm_link4")
    assert [j.name for j in rov.description.joints] == ["axis_e", "axis_d", "axis_c", "axis_b"]
    assert (rov.nq, rov.nv, rov.n_thrusters) == (11, 10, 8)
    assert {"jaw", "arm_base", "camera"} <= set(rov.frame_names)
    np.testing.assert_array_equal(rov.joint_torque_limits_Nm, np.full(4, 9.0))


def test_vehicle_body_is_von_benzon_2022(rov):
    """The vehicle's own numbers (base_link before the arm base is merged into it): read from the URDF."""
    spec_rov = load_vehicle(NAME, added_mass=False)
    base = rov.description.links[0]
    arm_base_mass = 0.234
    assert base.mass_kg == pytest.approx(13.5 + arm_base_mass)
    assert base.quadratic_damping == pytest.approx([141, 217, 190, 1.192, 0.470, 1.500])
    np.testing.assert_allclose(np.diag(base.linear_damping), [13.7, 0, 33.0, 0, 0.8, 0], atol=1e-12)
    # added mass: the vehicle's diagonal plus the arm base's small estimate
    assert np.diag(base.added_mass)[:3] == pytest.approx([6.3567, 7.1206, 18.6863], abs=0.2)
    assert spec_rov.description.links[0].displaced_volume_m3 == pytest.approx(0.0134 + 0.157e-3)


def test_thrusters_are_the_heavy_layout_with_t200_limits(rov):
    """8 x T200: four horizontal at 45° (x, y thrust ±0.707 each), four vertical pushing down (FRD +z) at
    (±0.118, ±0.215) m; +51.44 N / −39.90 N each (5.245 / 4.069 kgf at 16 V)."""
    thrusters = rov.description.thrusters
    np.testing.assert_allclose(rov.thrust_limits_N, 5.245 * 9.80665, rtol=1e-4)
    np.testing.assert_allclose(rov.reverse_thrust_limits_N, 4.069 * 9.80665, rtol=1e-4)
    horizontal = [t for t in thrusters if abs(t.direction[2]) < 1e-12]
    vertical = [t for t in thrusters if t.direction[2] == pytest.approx(1.0)]
    assert len(horizontal) == 4 and len(vertical) == 4
    for t in horizontal:
        np.testing.assert_allclose(np.abs(t.direction[:2]), math.sqrt(0.5), rtol=1e-12)
    np.testing.assert_allclose(sorted(abs(t.position_m[0]) for t in vertical), [0.118] * 4)
    np.testing.assert_allclose([abs(t.position_m[1]) for t in vertical], [0.215] * 4)
    B = actuator_matrix(rov, rov.neutral_configuration())[:6, :8]
    assert np.linalg.matrix_rank(B) == 6  # the eight span every base direction
    np.testing.assert_allclose(B[2, 4:], 1.0)  # heave: the vertical thrusters
    np.testing.assert_allclose(np.abs(B[5, :4]), 0.707107 * (0.14 + 0.092), rtol=0.05)  # the yaw arm ≈ 0.164 m


def test_arm_is_mounted_below_the_bow_and_hangs_down(rov):
    q = rov.neutral_configuration()
    mount = dyn.frame_pose(rov, q, "arm_base")
    np.testing.assert_allclose(mount[:3, 3], [0.19, 0.0, 0.12], atol=1e-12)  # FRD: forward and below
    # the arm's yaw axis (the URDF frame's z, uvms's −z of the same frame) points down
    np.testing.assert_allclose(-mount[:3, 2], [0.0, 0.0, 1.0], atol=1e-12)
    assert dyn.frame_pose(rov, q, "jaw")[2, 3] > 0.12  # the tool is below the mount


def test_wrist_camera_looks_along_the_tool_axis(rov):
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rov.neutral_configuration()
        q[7:] = rng.uniform(0.2, 3.0, 4)
        camera, jaw, wrist = (dyn.frame_pose(rov, q, f) for f in ("camera", "jaw", "arm_link4"))
        np.testing.assert_allclose(camera[:3, 2], jaw[:3, :3] @ [0.0, 0.0, -1.0], atol=1e-12)
        assert camera[:3, 2] @ (jaw[:3, 3] - wrist[:3, 3]) > 0.0  # towards the jaw
    assert rov.description.camera.width_px == 640


def test_mass_matrix_is_spd_and_the_arm_is_heavy_in_water(rov):
    rng = np.random.default_rng(1)
    for _ in range(10):
        q = rov.neutral_configuration()
        q[7:] = rng.uniform(0.0, 3.0, 4)
        assert np.linalg.eigvalsh(dyn.mass_matrix(rov, q)).min() > 0.0
    rho = rov.description.fluid_density_kg_m3
    net = rov.total_mass_kg() - rho * sum(lk.displaced_volume_m3 for lk in rov.description.links)
    assert 0.5 < net < 1.5  # 0.9 kg heavy: the arm and jaw (1.4 kg) displace 0.6 L; labs trim with foam


def test_wu_2018_preset_changes_only_the_vehicle_body(rov):
    wu = load_vehicle("bluerov2-heavy-alpha5-wu2018")
    assert wu.description.links[0].mass_kg == pytest.approx(11.5 + 0.234)
    assert wu.description.links[0].quadratic_damping == pytest.approx([18.18, 21.66, 36.99, 1.55, 1.55, 1.55])
    for a, b in zip(wu.description.links[1:], rov.description.links[1:]):
        np.testing.assert_array_equal(a.rigid_inertia, b.rigid_inertia)
    assert [t.max_thrust_N for t in wu.description.thrusters] == [t.max_thrust_N for t in rov.description.thrusters]


def test_packaged_urdf_is_the_generator_output():
    result = subprocess.run([sys.executable, str(ROOT / "tools" / "make_bluerov2_alpha5.py"), "--check"], check=False)
    assert result.returncode == 0, "run python tools/make_bluerov2_alpha5.py (the URDF is out of date)"


def test_cli_describe_and_convert(capsys, tmp_path):
    assert main(["describe", NAME]) == 0
    text = capsys.readouterr().out
    assert "thruster8" in text and "51.4" in text and "-39.9" in text and "axis_b" in text
    assert main(["describe", NAME, "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [t["name"] for t in data["thrusters"]][:2] == ["thruster1", "thruster2"]
    assert data["thrusters"][0]["max_reverse_thrust_N"] == pytest.approx(39.90)
    assert data["joints"][0]["torque_limit_Nm"] == 9.0 and data["camera"]["link"] == "arm_link4"
    assert main(["convert", NAME, str(tmp_path / "rov.urdf"), "--hydro", "gz"]) == 0
    assert "gz-sim-hydrodynamics-system" in (tmp_path / "rov.urdf").read_text()
    assert main(["convert", str(tmp_path / "rov.urdf"), str(tmp_path / "rov.toml")]) == 0
    assert load_vehicle(tmp_path / "rov.toml").n_thrusters == 8
    assert main(["convert", NAME, str(tmp_path / "rov.sdf")]) == 2  # an extension it cannot write
    assert ".urdf or .toml" in capsys.readouterr().err
