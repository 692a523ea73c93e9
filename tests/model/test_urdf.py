"""URDF import: two files written by hand for these tests, one per hydrodynamic dialect (``data/uuv_rov.urdf``:
UUV Simulator; ``data/gz_rov.urdf`` with ``data/gz_rov.toml``: gz-sim and an override file). Every number is
checked entry by entry against the file, signs included, after the FLU → FRD turn (x kept, y and z negated:
p = F p', I = F I' F, A = T A' T; UUV Simulator's matrices are FRD already). Then the refusals, each a
ConfigError naming the element, and the timing of a warm import."""

from __future__ import annotations

import math
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from uvms import ConfigError, load_vehicle
from uvms.model import layout as K
from uvms.model.hydro import rigid_body_inertia
from uvms.model.shapes import Box, Capsule, Sphere

pytestmark = pytest.mark.filterwarnings("ignore:.*zWW. a legacy name:UserWarning")  # gz_rov's (tested below)

DATA = Path(__file__).resolve().parent / "data"
UUV = DATA / "uuv_rov.urdf"
GZ = DATA / "gz_rov.toml"
G = 9.81


@pytest.fixture(scope="module")
def uuv():
    return load_vehicle(UUV)


@pytest.fixture(scope="module")
def gz():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # its legacy name zWW (test_gz_legacy_name_warns)
        return load_vehicle(GZ)


def link(model, name):
    return model.description.links[model.link_names.index(name)]


# --- UUV Simulator ---------------------------------------------------------------------------------------------
def test_uuv_structure(uuv):
    assert uuv.name == "uuv_rov"
    assert uuv.link_names == ("base_link", "arm_link")
    assert (uuv.n_joints, uuv.n_thrusters) == (1, 2)  # the two continuous thruster joints are not DOFs
    assert uuv.frame_names == ("base", "base_link", "arm_link", "tool")
    assert uuv.description.fluid_density_kg_m3 == 1028.0
    assert all(lk.kind == "body" for lk in uuv.description.links)


def test_uuv_rigid_inertia_entry_by_entry(uuv):
    base = link(uuv, "base_link")
    assert base.mass_kg == 20.0
    np.testing.assert_array_equal(base.cog_m, [0.01, -0.02, 0.03])  # FLU (0.01, 0.02, -0.03)
    np.testing.assert_array_equal(base.inertia_cog_kg_m2, [[2.0, -0.1, -0.2], [-0.1, 2.5, 0.3], [-0.2, 0.3, 3.0]])
    np.testing.assert_allclose(base.rigid_inertia, rigid_body_inertia(20.0, np.array([0.01, -0.02, 0.03]),
                                                                      base.inertia_cog_kg_m2), rtol=0, atol=1e-15)
    assert base.rigid_inertia[0, 4] == pytest.approx(20.0 * 0.03)  # −m S(r_g): row x, column q is m z_g (Fossen)


def test_uuv_fixed_tool_is_merged_into_the_arm(uuv):
    """arm_link (2 kg at x = 0.1) + tool (0.5 kg at x = 0.2): 2.5 kg at x = 0.12, the inertias moved to it."""
    arm = link(uuv, "arm_link")
    assert arm.mass_kg == pytest.approx(2.5)
    np.testing.assert_allclose(arm.cog_m, [0.12, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(np.diag(arm.inertia_cog_kg_m2),
                               [0.011, 0.02 + 2 * 0.02**2 + 0.001 + 0.5 * 0.08**2, 0.02 + 2 * 0.02**2 + 0.001
                                + 0.5 * 0.08**2], rtol=1e-12)
    tool = uuv.description.frames[0]
    assert tool.name == "tool" and uuv.link_names[tool.link] == "arm_link"
    np.testing.assert_array_equal(tool.position_m, [0.2, 0.0, 0.0])


def test_uuv_added_mass_and_damping_entry_by_entry(uuv):
    base = link(uuv, "base_link")
    expected = np.zeros((6, 6))
    expected[np.diag_indices(6)] = (10, 12, 14, 1, 2, 3)
    expected[1, 5] = expected[5, 1] = 0.5
    expected[2, 4] = expected[4, 2] = -0.4
    np.testing.assert_array_equal(base.added_mass, expected)  # UUV Simulator's matrices are FRD: unchanged
    np.testing.assert_array_equal(base.linear_damping, np.diag([20, 25, 30, 4, 5, 6]))  # −(the derivatives)
    np.testing.assert_array_equal(base.quadratic_damping, [100, 120, 140, 7, 8, 9])
    arm = link(uuv, "arm_link")
    assert arm.linear_damping[1, 5] == arm.linear_damping[5, 1] == 0.2
    assert arm.added_mass[2, 4] == -0.1 and arm.added_mass[1, 5] == 0.1
    np.testing.assert_array_equal(arm.quadratic_damping, [5, 6, 7, 0.1, 0.2, 0.3])


def test_uuv_weight_minus_buoyancy(uuv):
    """W − B and its moment, as the body row packs them: centre of buoyancy = CoG + (0, 0, 0.05) FLU."""
    base = link(uuv, "base_link")
    assert base.displaced_volume_m3 == 0.02
    np.testing.assert_allclose(base.cob_m, [0.01, -0.02, -0.02], atol=1e-15)  # FLU (0.01, 0.02, 0.02)
    row = uuv.arrays[0][0]
    assert row[K.RESTORING] == pytest.approx((20.0 - 1028.0 * 0.02) * G)
    np.testing.assert_allclose(row[K.RESTORING + 1:K.RESTORING + 4],
                               G * (20.0 * base.cog_m - 1028.0 * 0.02 * base.cob_m), rtol=1e-14)


def test_uuv_thrusters_entry_by_entry(uuv):
    t0, t1 = uuv.description.thrusters
    assert (t0.name, t1.name) == ("thruster_0_joint", "thruster_1_joint")
    np.testing.assert_array_equal(t0.position_m, [-0.4, -0.2, -0.1])  # FLU (−0.4, 0.2, 0.1)
    np.testing.assert_array_equal(t0.direction, [1.0, 0.0, 0.0])
    assert (t0.max_thrust_N, t0.reverse_limit_N, t0.time_constant_s) == (50.0, 40.0, 0.05)
    np.testing.assert_allclose(t1.position_m, [0.0, 0.0, -0.15], atol=1e-15)
    np.testing.assert_allclose(t1.direction, [0.0, -1.0, 0.0], atol=1e-15)  # x turned by yaw π/2: FLU +y
    assert (t1.max_thrust_N, t1.reverse_limit_N, t1.time_constant_s) == (30.0, 30.0, 0.0)


def test_uuv_joint_and_shapes(uuv):
    joint = uuv.description.joints[0]
    np.testing.assert_array_equal(joint.offset_m, [0.4, 0.0, 0.2])
    np.testing.assert_array_equal(joint.axis, [0.0, -1.0, 0.0])
    assert joint.torque_limit_Nm == 30.0 and joint.angle_limits_rad == pytest.approx((-1.0, 1.5))
    hull, arm = uuv.description.shapes
    assert isinstance(hull.shape, Box) and hull.shape.half_extents_m == pytest.approx((0.4, 0.3, 0.2))
    assert isinstance(arm.shape, Capsule)  # a 0.2 m cylinder of radius 0.03: its capsule, along the arm's x
    assert (arm.shape.radius_m, arm.shape.half_length_m) == pytest.approx((0.03, 0.07))
    np.testing.assert_allclose(np.abs(arm.rotation[:, 0]), [1.0, 0.0, 0.0], atol=1e-15)


# --- gz-sim with an override file ------------------------------------------------------------------------------
def test_gz_added_mass_damping_signs(gz):
    """M_A = −[xDotU …] and D = −[xU …] in FLU, turned to FRD: entries coupling an unflipped axis (x, roll) with a
    flipped one (y, z, pitch, yaw) change sign (xDotW, xW), the others keep it (yDotR)."""
    base = link(gz, "base_link")
    expected = np.diag([5.0, 6.0, 7.0, 0.1, 0.2, 0.3])
    expected[0, 2] = expected[2, 0] = -0.2  # xDotW = zDotU = −0.2: FLU +0.2, FRD −0.2
    expected[1, 5] = expected[5, 1] = 0.4  # yDotR = nDotV = −0.4: FLU and FRD +0.4
    np.testing.assert_array_equal(base.added_mass, expected)
    D = np.diag([10.0, 11.0, 12.0, 1.0, 2.0, 3.0])
    D[0, 2] = -0.5  # xW = −0.5: FLU +0.5, FRD −0.5 (not symmetric: only X depends on w)
    np.testing.assert_array_equal(base.linear_damping, D)
    np.testing.assert_array_equal(base.quadratic_damping, [50, 60, 70, 4, 5, 6])  # zWW: the legacy name


def test_gz_legacy_name_warns():
    with pytest.warns(UserWarning, match="zWW: a legacy name"):
        load_vehicle(GZ)


def test_gz_buoyancy_from_the_collision_volume(gz):
    """gz-sim's Buoyancy system: the base's box 0.3 × 0.25 × 0.2 m centred 5 cm up; the arm's sphere."""
    base, arm = link(gz, "base_link"), link(gz, "arm_link")
    assert base.displaced_volume_m3 == pytest.approx(0.015)
    np.testing.assert_allclose(base.cob_m, [0.0, 0.0, -0.05], atol=1e-15)
    assert arm.displaced_volume_m3 == pytest.approx(4.0 / 3.0 * math.pi * 0.05**3)
    np.testing.assert_allclose(arm.cob_m, [0.0, 0.0, 0.1], atol=1e-15)
    assert gz.arrays[0][0, K.RESTORING] == pytest.approx((15.0 - 1000.0 * 0.015) * G, abs=1e-12)
    assert isinstance(gz.description.shapes[1].shape, Sphere)


def test_gz_fluid_added_mass(gz):
    arm = link(gz, "arm_link")
    expected = np.diag([0.3, 0.9, 0.9, 0.001, 0.004, 0.004])
    expected[0, 2] = expected[2, 0] = -0.02  # xz = 0.02 in FLU
    expected[1, 5] = expected[5, 1] = 0.05  # yr
    np.testing.assert_array_equal(arm.added_mass, expected)


def test_gz_joint_thrusters_and_overrides(gz):
    assert gz.name == "gz_rov_with_camera"
    joint = gz.description.joints[0]
    np.testing.assert_allclose(joint.rotation, [[1, 0, 0], [0, math.cos(0.3), -math.sin(0.3)],
                                                [0, math.sin(0.3), math.cos(0.3)]], atol=1e-15)  # F Rx(0.3) F
    np.testing.assert_array_equal(joint.offset_m, [0.2, -0.1, 0.1])
    assert joint.torque_limit_Nm == 12.0  # the override beats the file's effort 10
    ta, tb = gz.description.thrusters
    np.testing.assert_array_equal(ta.position_m, [-0.15, -0.1, 0.0])
    assert (ta.max_thrust_N, ta.reverse_limit_N, ta.time_constant_s) == (40.0, 25.0, 0.1)
    np.testing.assert_allclose(tb.direction, [0.0, 0.0, -1.0], atol=1e-15)  # x pitched by −π/2: FLU +z, up
    assert (tb.max_thrust_N, tb.reverse_limit_N, tb.time_constant_s) == (20.0, 20.0, 0.0)
    camera = gz.description.camera
    assert gz.link_names[camera.link] == "arm_link"
    np.testing.assert_array_equal(camera.position_m, [0.0, 0.0, 0.15])
    tool = gz.description.frames[0]
    assert tool.name == "tool" and "tool" in gz.frame_names


def test_a_urdf_without_its_override_file_names_what_is_missing(tmp_path):
    """The gz file has thrust limits and joint limits: it loads on its own too; a file without thrust limits
    says which key to add."""
    text = (DATA / "gz_rov.urdf").read_text().replace("<max_thrust_cmd>40</max_thrust_cmd>", "")
    path = tmp_path / "no_limit.urdf"
    path.write_text(text)
    with pytest.raises(ConfigError, match=r"thrusters\.thruster_a\.max_thrust_N.*thruster_defaults"):
        load_vehicle(path)


# --- refusals --------------------------------------------------------------------------------------------------
def _variant(tmp_path, old: str, new: str, source: Path = UUV) -> Path:
    text = source.read_text()
    assert old in text
    path = tmp_path / "variant.urdf"
    path.write_text(text.replace(old, new))
    return path


def test_refuses_a_closed_chain(tmp_path):
    loop = ('<joint name="loop" type="revolute"><parent link="base_link"/><child link="tool"/>'
            '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>\n  <gazebo>')
    path = _variant(tmp_path, "<gazebo>", loop)
    with pytest.raises(ConfigError, match=r"joint 'loop'.*closed chain.*'tool'.*'tool_joint'"):
        load_vehicle(path)


def test_refuses_a_continuous_joint_that_is_not_a_thruster(tmp_path):
    path = _variant(tmp_path, '<joint name="shoulder" type="revolute">', '<joint name="shoulder" type="continuous">')
    with pytest.raises(ConfigError, match=r"joint 'shoulder'.*continuous joint that no thruster plugin names"):
        load_vehicle(path)


def test_refuses_a_prismatic_joint(tmp_path):
    path = _variant(tmp_path, '<joint name="shoulder" type="revolute">', '<joint name="shoulder" type="prismatic">')
    with pytest.raises(ConfigError, match=r"joint 'shoulder'.*'prismatic'"):
        load_vehicle(path)


def test_refuses_a_moving_link_without_an_inertial(tmp_path):
    text = UUV.read_text()
    start = text.index('<link name="arm_link">')
    end = text.index("</inertial>", start) + len("</inertial>")
    path = tmp_path / "no_inertial.urdf"
    path.write_text(text[:start] + '<link name="arm_link">' + text[end:].replace(
        '<mass value="0.5"/>', '<mass value="0.5"/>', 1))
    # the tool (0.5 kg) is fixed to the arm, so take its inertial away as well
    text2 = path.read_text()
    tool = text2.index('<link name="tool">')
    path.write_text(text2[:tool] + '<link name="tool"/>' + text2[text2.index("</link>", tool) + len("</link>"):])
    with pytest.raises(ConfigError, match=r"link 'arm_link'.*has no <inertial>"):
        load_vehicle(path)


def test_symmetrizes_nearly_symmetric_added_mass_with_a_warning(tmp_path):
    path = _variant(tmp_path, "0 0.5 0 0 0 3", "0 0.5001 0 0 0 3")  # 1e-4 of the largest entry (14)
    with pytest.warns(UserWarning, match=r"added_mass\[11\] \(row 1, column 5\)/added_mass\[31\]"):
        model = load_vehicle(path)
    base = link(model, "base_link")
    assert base.added_mass[1, 5] == base.added_mass[5, 1] == pytest.approx(0.50005)


def test_refuses_asymmetric_added_mass(tmp_path):
    path = _variant(tmp_path, "0 0.5 0 0 0 3", "0 0.9 0 0 0 3")
    with pytest.raises(ConfigError, match=r"link 'base_link'/hydrodynamic_model/added_mass: the added mass is not "
                       r"symmetric: added_mass\[\d+\]"):
        load_vehicle(path)


def test_refuses_positive_damping_derivatives(tmp_path):
    path = _variant(tmp_path, "<linear_damping>-20 -25", "<linear_damping>20 -25")
    with pytest.raises(ConfigError, match="linear_damping.*positive linear damping derivative"):
        load_vehicle(path)


def test_refuses_quadratic_cross_terms(tmp_path):
    path = _variant(tmp_path, "<xUabsU>-50</xUabsU>", "<xUabsU>-50</xUabsU><xUabsV>-1</xUabsV>", DATA / "gz_rov.urdf")
    with pytest.raises(ConfigError, match="xUabsV.*quadratic cross term"):
        load_vehicle(path)


def test_override_names_must_exist(tmp_path):
    toml = tmp_path / "bad.toml"
    toml.write_text(f'urdf = "{(DATA / "gz_rov.urdf").as_posix()}"\n[joints.wrist]\ntorque_limit_Nm = 1.0\n')
    with pytest.raises(ConfigError, match=r"joints\.wrist: the URDF has no joint 'wrist'"):
        load_vehicle(toml)


def test_mesh_becomes_its_bounding_box(tmp_path):
    (tmp_path / "part.obj").write_text("v -0.1 -0.2 -0.3\nv 0.3 0.2 0.1\nv 0 0 0\nf 1 2 3\n")
    text = UUV.read_text().replace('<geometry><box size="0.8 0.6 0.4"/></geometry>',
                                   '<geometry><mesh filename="part.obj" scale="2 1 1"/></geometry>')
    path = tmp_path / "mesh.urdf"
    path.write_text(text)
    with pytest.warns(UserWarning, match="replaced by its bounding box"):
        model = load_vehicle(path)
    hull = model.description.shapes[0]
    assert hull.shape.half_extents_m == pytest.approx((0.4, 0.2, 0.2))
    np.testing.assert_allclose(hull.position_m, [0.2, 0.0, 0.1], atol=1e-15)  # FLU centre (0.2, 0, −0.1)


def test_xacro_goes_through_xacrodoc(tmp_path):
    pytest.importorskip("xacrodoc")
    text = UUV.read_text().replace('<robot name="uuv_rov">',
                                   '<robot name="uuv_rov" xmlns:xacro="http://www.ros.org/wiki/xacro">\n'
                                   '  <xacro:property name="base_mass" value="20.0"/>')
    text = text.replace('<mass value="20.0"/>', '<mass value="${base_mass}"/>')
    path = tmp_path / "rov.urdf.xacro"
    path.write_text(text)
    model = load_vehicle(path)
    assert link(model, "base_link").mass_kg == 20.0 and model.n_thrusters == 2


def test_warm_import_takes_less_than_a_second():
    load_vehicle(UUV)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        start = time.perf_counter()
        for name in (UUV, GZ, "bluerov2-heavy-alpha5"):
            load_vehicle(name)
        elapsed = time.perf_counter() - start
    assert elapsed < 1.0, f"three warm imports took {elapsed:.3f} s"
