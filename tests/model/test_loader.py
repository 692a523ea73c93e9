"""The vehicle file: the default AIAUV's numbers (docs/vehicle-model.md §1), the effect switches, and one ConfigError
per validation rule, each naming the field path and what is allowed."""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import random_state

from uvms import ConfigError, load_vehicle
from uvms import dynamics as dyn
from uvms.model.loader import builtin_vehicles

RHO = 1026.0
R_HULL = 0.09
LENGTHS = (0.62, 0.10, 0.59, 0.10, 0.80, 0.10, 0.59, 0.10, 0.37)


# --- the default vehicle ------------------------------------------------------------------------------------
def test_aiauv_is_builtin():
    assert "aiauv" in builtin_vehicles()


def test_aiauv_sizes(aiauv):
    assert aiauv.n_bodies == 9
    assert (aiauv.nq, aiauv.nv) == (15, 14)
    assert aiauv.n_joints == 8
    assert aiauv.n_thrusters == 7
    assert aiauv.link_names[0] == "link1" and aiauv.link_names[-1] == "link5"
    assert aiauv.frame_names == ("base",) + aiauv.link_names + ("camera",)


def test_aiauv_joints_alternate_yaw_and_pitch(aiauv):
    joints = aiauv.description.joints
    for j, joint in enumerate(joints):
        expected = (0.0, 0.0, 1.0) if j % 2 == 0 else (0.0, 1.0, 0.0)
        np.testing.assert_array_equal(joint.axis, expected)
        assert (joint.parent, joint.child) == (j, j + 1)
        np.testing.assert_allclose(joint.offset_m, (LENGTHS[j], 0.0, 0.0), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(aiauv.joint_torque_limits_Nm, np.full(8, 20.0))
    np.testing.assert_allclose(aiauv.joint_angle_limits_rad, np.tile([-math.pi / 2, math.pi / 2], (8, 1)))


def test_aiauv_joint_positions_when_straight(aiauv):
    """docs/vehicle-model.md row 13: at zero angles the joints sit at x = 0.62, 0.72, 1.31, 1.41, 2.21, 2.31, 2.90 and
    3.00 m."""
    poses = dyn.link_poses(aiauv, aiauv.neutral_configuration())
    np.testing.assert_allclose(poses[1:, 0, 3], [0.62, 0.72, 1.31, 1.41, 2.21, 2.31, 2.90, 3.00], atol=1e-12)
    np.testing.assert_allclose(poses[:, 1:3, 3], 0.0, atol=1e-15)


def test_aiauv_links_lengths_radii_and_neutral_masses(aiauv):
    links = aiauv.description.links
    assert tuple(link.length_m for link in links) == LENGTHS
    assert sum(link.length_m for link in links) == pytest.approx(3.37, abs=1e-12)
    for link in links:
        assert link.radius_m == R_HULL
        volume = math.pi * R_HULL**2 * link.length_m
        assert link.displaced_volume_m3 == pytest.approx(volume, rel=1e-14)
        assert link.mass_kg == pytest.approx(RHO * volume, rel=1e-14)
        np.testing.assert_allclose(link.cob_m, (link.length_m / 2, 0.0, 0.0), atol=1e-15)
    assert aiauv.total_mass_kg() == pytest.approx(88.0, abs=0.05)  # docs/vehicle-model.md row 4 (at 1026 kg/m³)
    assert aiauv.description.fluid_density_kg_m3 == RHO


def test_aiauv_thrusters(aiauv):
    """docs/vehicle-model.md row 14: seven ±60 N thrusters at x = 0.96, 1.07, 1.65, 1.94, 1.94, 2.55 and 2.66 m
    (straight body)."""
    thrusters = aiauv.description.thrusters
    np.testing.assert_array_equal(aiauv.thrust_limits_N, np.full(7, 60.0))
    poses = dyn.link_poses(aiauv, aiauv.neutral_configuration())
    x = [(poses[t.link] @ np.r_[t.position_m, 1.0])[0] for t in thrusters]
    np.testing.assert_allclose(x, [0.96, 1.07, 1.65, 1.94, 1.94, 2.55, 2.66], atol=1e-12)
    for t in thrusters:
        assert np.linalg.norm(t.direction) == pytest.approx(1.0, abs=1e-15)
    vertical = [t.name for t in thrusters if t.direction[2] == 1.0]
    surge = [t.name for t in thrusters if t.direction[0] == 1.0]
    assert len(vertical) == 3 and len(surge) == 2


def test_aiauv_camera(aiauv):
    cam = aiauv.description.camera
    assert aiauv.link_names[cam.link] == "link5"
    np.testing.assert_array_equal(cam.position_m, (0.37, 0.0, 0.0))
    # optical axis (camera z) along x of link 5
    np.testing.assert_array_equal(cam.rotation[:, 2], (1.0, 0.0, 0.0))
    assert (cam.width_px, cam.height_px, cam.fx_px, cam.cx_px, cam.cy_px) == (640, 480, 500.0, 320.0, 240.0)
    T = dyn.frame_pose(aiauv, aiauv.neutral_configuration(), "camera")
    np.testing.assert_allclose(T[:3, 3], (3.37, 0.0, 0.0), atol=1e-12)


def test_middle_link_strip_theory_numbers(aiauv):
    """docs/vehicle-model.md row 7 (given at ρ = 1000: A22 20.4 kg, A26 8.14 kg m, A66 4.34 kg m²), scaled to ρ = 1026,
    and the formulas A22 = ρπr²L, A26 = ρπr²L²/2, A66 = ρπr²L³/3 exactly."""
    link = aiauv.description.links[aiauv.link_names.index("link3")]
    A = link.added_mass
    L = link.length_m
    ma = RHO * math.pi * R_HULL**2
    scale = RHO / 1000.0
    assert A[1, 1] == pytest.approx(20.4 * scale, rel=3e-3)
    assert A[1, 5] == pytest.approx(8.14 * scale, rel=3e-3)
    assert A[5, 5] == pytest.approx(4.34 * scale, rel=3e-3)
    assert A[1, 1] == pytest.approx(ma * L, rel=1e-14) and A[2, 2] == pytest.approx(ma * L, rel=1e-14)
    assert A[1, 5] == pytest.approx(ma * L**2 / 2, rel=1e-14) and A[5, 1] == A[1, 5]
    assert A[2, 4] == pytest.approx(-ma * L**2 / 2, rel=1e-14) and A[4, 2] == A[2, 4]
    assert A[5, 5] == pytest.approx(ma * L**3 / 3, rel=1e-14) and A[4, 4] == A[5, 5]
    assert A[0, 0] == pytest.approx(0.2 * ma * L, rel=1e-14)  # row 8, α = 0.2
    assert A[3, 3] == 0.0
    # rigid inertia about the CG (row 6, given at ρ = 1000: I_xx 0.082, I_yy 1.13 kg m²)
    assert link.inertia_cog_kg_m2[0, 0] == pytest.approx(0.082 * scale, rel=1e-2)
    assert link.inertia_cog_kg_m2[1, 1] == pytest.approx(1.13 * scale, rel=5e-3)
    np.testing.assert_allclose(link.cog_m, (0.40, 0.0, 0.02), atol=1e-15)


def test_switching_added_mass_off_gives_the_rigid_mass_matrix(aiauv, rigid_aiauv):
    no_added = load_vehicle("aiauv", added_mass=False)
    rng = np.random.default_rng(2)
    for _ in range(5):
        q, _ = random_state(aiauv, rng)
        rigid = np.zeros((aiauv.nv, aiauv.nv))
        added = np.zeros((aiauv.nv, aiauv.nv))
        for link in aiauv.description.links:
            J = dyn.frame_jacobian(aiauv, q, link.name)
            rigid += J.T @ link.rigid_inertia @ J
            added += J.T @ link.added_mass @ J
        M0 = dyn.mass_matrix(no_added, q)
        np.testing.assert_allclose(M0, rigid, rtol=0, atol=1e-12 * np.abs(rigid).max())
        np.testing.assert_array_equal(M0, dyn.mass_matrix(rigid_aiauv, q))
        np.testing.assert_allclose(
            dyn.mass_matrix(aiauv, q), rigid + added, rtol=0, atol=1e-12 * np.abs(rigid).max()
        )
        assert np.abs(added).max() > 1.0


def test_switching_restoring_and_damping_off(aiauv):
    rng = np.random.default_rng(3)
    no_restoring = load_vehicle("aiauv", restoring=False)
    no_damping = load_vehicle("aiauv", damping=False)
    for _ in range(5):
        q, zeta = random_state(aiauv, rng)
        assert np.abs(dyn.restoring_forces(aiauv, q)).max() > 0.1
        np.testing.assert_array_equal(dyn.restoring_forces(no_restoring, q), np.zeros(aiauv.nv))
        assert np.abs(dyn.damping_matrix(aiauv, q, zeta)).max() > 0.1
        np.testing.assert_array_equal(dyn.damping_matrix(no_damping, q, zeta), np.zeros((aiauv.nv, aiauv.nv)))
        # the other terms are untouched
        np.testing.assert_array_equal(dyn.mass_matrix(no_restoring, q), dyn.mass_matrix(aiauv, q))
        np.testing.assert_array_equal(dyn.restoring_forces(no_damping, q), dyn.restoring_forces(aiauv, q))
        np.testing.assert_array_equal(
            dyn.coriolis_matrix(no_damping, q, zeta), dyn.coriolis_matrix(aiauv, q, zeta)
        )


def test_with_options_equals_loading_with_options(aiauv):
    a = aiauv.with_options(added_mass=False, damping=False, restoring=False)
    b = load_vehicle("aiauv", added_mass=False, damping=False, restoring=False)
    np.testing.assert_array_equal(a.arrays[0], b.arrays[0])
    np.testing.assert_array_equal(a.arrays[1], b.arrays[1])
    assert not np.array_equal(aiauv.arrays[0], a.arrays[0])


def test_unknown_frame_lists_the_frames(aiauv):
    with pytest.raises(ConfigError) as info:
        dyn.frame_pose(aiauv, aiauv.neutral_configuration(), "link9")
    assert info.value.field == "frame"
    assert "link9" in str(info.value) and "camera" in str(info.value) and "joint_link4" in str(info.value)


# --- validation: one bad file per rule ----------------------------------------------------------------------
THREE_LINKS = """\
name = "three"

[[links]]
name = "a"
length_m = 0.5
radius_m = 0.1

[[links]]
name = "b"
length_m = 0.4
radius_m = 0.1

[[links]]
name = "c"
length_m = 0.3
radius_m = 0.1

[[joints]]
name = "j1"
parent = "a"
child = "b"
axis = [0.0, 0.0, 1.0]

[[joints]]
name = "j2"
parent = "b"
child = "c"
axis = [0.0, 1.0, 0.0]

[[thrusters]]
name = "t1"
link = "b"
position_m = [0.2, 0.0, 0.0]
direction = [0.0, 1.0, 0.0]

[camera]
link = "c"
position_m = [0.3, 0.0, 0.0]
"""

LINK_B = 'name = "b"\nlength_m = 0.4\n'
JOINT_J2 = 'name = "j2"\nparent = "b"\nchild = "c"\n'
CAMERA = "position_m = [0.3, 0.0, 0.0]\n"
DIRECTION = "direction = [0.0, 1.0, 0.0]"

# (id, (old, new) replacement in THREE_LINKS, expected field, fragments that str(err) must contain)
BAD_FILES = [
    (
        "unknown top-level key",
        ('name = "three"\n', 'name = "three"\ncolour = "red"\n'),
        "colour",
        ["unknown key", "keys documented"],
    ),
    ("unknown link key", (LINK_B, LINK_B + 'colour = "red"\n'), "links[1].colour", ["unknown key"]),
    ("zero mass", (LINK_B, LINK_B + "mass_kg = 0.0\n"), "links[1].mass_kg", ["0.0", "> 0"]),
    ("negative mass", (LINK_B, LINK_B + "mass_kg = -2.0\n"), "links[1].mass_kg", ["-2.0", "> 0"]),
    ("negative length", (LINK_B, 'name = "b"\nlength_m = -0.4\n'), "links[1].length_m", ["-0.4", "> 0"]),
    (
        "zero radius",
        ("length_m = 0.3\nradius_m = 0.1", "length_m = 0.3\nradius_m = 0.0"),
        "links[2].radius_m",
        ["0.0", "> 0"],
    ),
    (
        "zero thruster direction",
        (DIRECTION, "direction = [0.0, 0.0, 0.0]"),
        "thrusters[0].direction",
        ["zero vector", "unit vector"],
    ),
    (
        "non-unit thruster direction",
        (DIRECTION, "direction = [0.0, 1.1, 0.0]"),
        "thrusters[0].direction",
        ["1.1", "unit vector"],
    ),
    (
        "non-unit joint axis",
        ("axis = [0.0, 0.0, 1.0]", "axis = [0.0, 0.0, 2.0]"),
        "joints[0].axis",
        ["norm 2", "unit vector"],
    ),
    (
        "child with two parents",
        (JOINT_J2, 'name = "j2"\nparent = "a"\nchild = "b"\n'),
        "joints[1].child",
        ["already has a parent", "at most one joint"],
    ),
    (
        "joint onto itself",
        (JOINT_J2, 'name = "j2"\nparent = "c"\nchild = "c"\n'),
        "joints[1].child",
        ["itself", "a different link"],
    ),
    (
        "unknown child link",
        (
            JOINT_J2 + "axis = [0.0, 1.0, 0.0]\n",
            'name = "j2"\nparent = "b"\nchild = "b2"\naxis = [0.0, 1.0, 0.0]\n',
        ),
        "joints[1].child",
        ["unknown link", "'b2'"],
    ),
    (
        "link reached by no joint",
        ("[[joints]]\n" + JOINT_J2 + "axis = [0.0, 1.0, 0.0]\n", ""),
        "joints",
        ["2 links without a parent", "exactly one base link"],
    ),
    (
        "cycle",
        ('parent = "a"\nchild = "b"', 'parent = "c"\nchild = "b"'),
        "joints[0].parent",
        ["cycle", "tree rooted at the base link"],
    ),
    (
        "unknown parent",
        ('parent = "a"\nchild = "b"', 'parent = "zz"\nchild = "b"'),
        "joints[0].parent",
        ["unknown link 'zz'", "one of ['a', 'b', 'c']"],
    ),
    (
        "unknown thruster link",
        ('link = "b"', 'link = "q"'),
        "thrusters[0].link",
        ["'q'", "one of ['a', 'b', 'c']"],
    ),
    ("unknown camera link", ('link = "c"', 'link = "q"'), "camera.link", ["'q'", "one of ['a', 'b', 'c']"]),
    (
        "duplicate link name",
        ('name = "c"\nlength_m = 0.3', 'name = "a"\nlength_m = 0.3'),
        "links[2].name",
        ["duplicate", "as links[0].name", "unique names"],
    ),
    (
        "inertia not positive definite",
        (LINK_B, LINK_B + "inertia_cog_kg_m2 = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]]\n"),
        "links[1].inertia_cog_kg_m2",
        ["not positive definite", "symmetric positive-definite"],
    ),
    (
        "inertia not symmetric",
        (LINK_B, LINK_B + "inertia_cog_kg_m2 = [[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]\n"),
        "links[1].inertia_cog_kg_m2",
        ["not symmetric", "symmetric positive-definite"],
    ),
    (
        "camera rotation a reflection",
        (CAMERA, CAMERA + "rotation = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]]\n"),
        "camera.rotation",
        ["not a proper rotation", "det +1"],
    ),
    (
        "camera rotation not orthonormal",
        (CAMERA, CAMERA + "rotation = [[1.0, 0.1, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]\n"),
        "camera.rotation",
        ["not a proper rotation", "orthonormal"],
    ),
    (
        "empty angle limits",
        ("axis = [0.0, 0.0, 1.0]\n", "axis = [0.0, 0.0, 1.0]\nangle_limits_deg = [30.0, -30.0]\n"),
        "joints[0].angle_limits_deg",
        ["empty", "lower < upper"],
    ),
    # --- issue #12, item 14: every number finite, named with its index ---------------------------------------
    ("NaN thruster direction", (DIRECTION, "direction = [0.0, nan, 0.0]"), "thrusters[0].direction[1]",
     ["got nan", "a finite number"]),
    ("NaN thruster position", ("position_m = [0.2, 0.0, 0.0]", "position_m = [nan, 0.0, 0.0]"),
     "thrusters[0].position_m[0]", ["got nan", "a finite number"]),
    ("inf joint axis", ("axis = [0.0, 0.0, 1.0]", "axis = [0.0, 0.0, inf]"), "joints[0].axis[2]",
     ["got inf", "a finite number"]),
    ("NaN inertia entry", (LINK_B, LINK_B + "inertia_cog_kg_m2 = [[nan, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]\n"),
     "links[1].inertia_cog_kg_m2[0][0]", ["got nan"]),
    ("NaN mass", (LINK_B, LINK_B + "mass_kg = nan\n"), "links[1].mass_kg", ["got nan", "a finite number"]),
    ("infinite angle limit", ("axis = [0.0, 0.0, 1.0]\n", "axis = [0.0, 0.0, 1.0]\nangle_limits_deg = [-90.0, inf]\n"),
     "joints[0].angle_limits_deg[1]", ["got inf"]),
    ("NaN principal point", (CAMERA, CAMERA + "cx_px = nan\n"), "camera.cx_px", ["got nan"]),
    ("NaN camera rotation", (CAMERA, CAMERA + "rotation = [[0.0, 0.0, 1.0], [1.0, nan, 0.0], [0.0, 1.0, 0.0]]\n"),
     "camera.rotation[1][1]", ["got nan"]),
    ("NaN hydrodynamic coefficient", ('name = "three"\n', 'name = "three"\n[hydrodynamics]\nsurge_drag_coefficient = nan\n'),
     "hydrodynamics.surge_drag_coefficient", ["got nan"]),
    ("huge length", (LINK_B, 'name = "b"\nlength_m = 1e300\n'), "links[1].length_m", ["1e+300", "magnitude"]),
    ("direction of two numbers", (DIRECTION, "direction = [0.0, 1.0]"), "thrusters[0].direction",
     ["has 2 entries", "exactly 3"]),
    ("direction not a list", (DIRECTION, 'direction = "y"'), "thrusters[0].direction", ["'y'", "a list of 3 numbers"]),
    ("boolean mass", (LINK_B, LINK_B + "mass_kg = true\n"), "links[1].mass_kg", ["True", "a number"]),
    ("fractional pixel count", (CAMERA, CAMERA + "width_px = 640.0\n"), "camera.width_px", ["640.0", "an integer"]),
    # --- physically valid: bodies, mounts, a camera that a pinhole model can be -----------------------------
    ("centre of gravity off the link", (LINK_B, LINK_B + "cog_m = [0.2, 0.0, 0.15]\n"), "links[1].cog_m",
     ["outside link 'b'", "radius 0.1 m", "sqrt(y^2 + z^2) <= radius_m"]),
    ("centre of buoyancy beyond the link's end", (LINK_B, LINK_B + "cob_m = [0.5, 0.0, 0.0]\n"), "links[1].cob_m",
     ["outside link 'b'", "0 <= x <= length_m"]),
    ("joint far from its parent", ('child = "b"\n', 'child = "b"\noffset_m = [1.2, 0.0, 0.0]\n'),
     "joints[0].offset_m", ["too far from link 'a'", "one link length"]),
    ("thruster far from its link", ("position_m = [0.2, 0.0, 0.0]", "position_m = [0.2, 0.0, 0.6]"),
     "thrusters[0].position_m", ["too far from link 'b'", "one link length"]),
    ("camera far from its link", (CAMERA, "position_m = [5.0, 0.0, 0.0]\n"), "camera.position_m",
     ["too far from link 'c'"]),
    ("inertia that no body has", (LINK_B, LINK_B + "inertia_cog_kg_m2 = [[0.1, 0.0, 0.0], [0.0, 0.1, 0.0], [0.0, 0.0, 0.5]]\n"),
     "links[1].inertia_cog_kg_m2", ["I1 + I2 >= I3", "each principal moment at most the sum"]),
    ("added mass with negative energy",
     (LINK_B, LINK_B + "added_mass = " + str(np.diag([1.0, 1.0, -1.0, 0.0, 1.0, 1.0]).tolist()) + "\n"),
     "links[1].added_mass", ["not positive semi-definite", "kinetic energy"]),
    ("damping that adds energy",
     (LINK_B, LINK_B + "linear_damping = " + str(np.diag([1.0, 1.0, 1.0, -0.5, 1.0, 1.0]).tolist()) + "\n"),
     "links[1].linear_damping", ["adds energy", "D + D^T positive semi-definite"]),
    ("principal point outside the image", (CAMERA, CAMERA + "cy_px = 500.0\n"), "camera.cy_px",
     ["500 px lies outside the image", "0 <= cy_px <= 480"]),
]


def write_vehicle(tmp_path, old_new=None, name="vehicle.toml"):
    text = THREE_LINKS
    if old_new is not None:
        old, new = old_new
        assert text.count(old) >= 1, f"test setup: {old!r} not in the template"
        text = text.replace(old, new, 1)
    path = tmp_path / name
    path.write_text(text)
    return path


def test_the_template_is_valid(tmp_path):
    model = load_vehicle(write_vehicle(tmp_path))
    assert (model.n_bodies, model.nv, model.n_thrusters) == (3, 8, 1)
    assert model.description.camera is not None


@pytest.mark.parametrize(
    "old_new, field, fragments", [b[1:] for b in BAD_FILES], ids=[b[0] for b in BAD_FILES]
)
def test_bad_vehicle_file_names_the_field(tmp_path, old_new, field, fragments):
    path = write_vehicle(tmp_path, old_new)
    with pytest.raises(ConfigError) as info:
        load_vehicle(path)
    err = info.value
    assert err.field == field
    message = str(err)
    assert message.startswith(field + ":")
    for fragment in fragments:
        assert fragment in message, f"{fragment!r} not in {message!r}"
    if err.allowed is not None:
        assert f"(allowed: {err.allowed})" in message


def test_two_root_links(tmp_path):
    """Two links without a parent: a fourth link that no joint reaches."""
    path = write_vehicle(
        tmp_path,
        (
            '[[joints]]\nname = "j1"',
            '[[links]]\nname = "d"\nlength_m = 0.2\nradius_m = 0.1\n\n[[joints]]\nname = "j1"',
        ),
    )
    with pytest.raises(ConfigError) as info:
        load_vehicle(path)
    assert info.value.field == "joints"
    assert "2 links without a parent (['a', 'd'])" in str(info.value)
    assert "exactly one base link" in str(info.value)


def test_unknown_vehicle_name_lists_the_builtins():
    with pytest.raises(ConfigError) as info:
        load_vehicle("no_such_vehicle")
    assert info.value.field == "vehicle"
    assert "'no_such_vehicle'" in str(info.value) and "aiauv" in str(info.value)


def test_missing_file(tmp_path):
    path = tmp_path / "absent.toml"
    with pytest.raises(ConfigError) as info:
        load_vehicle(path)
    assert info.value.field == str(path)
    assert "file not found" in str(info.value)


def test_toml_syntax_error_names_the_file_and_the_line(tmp_path):
    path = write_vehicle(tmp_path, ('name = "three"', 'name = "three'))
    with pytest.raises(ConfigError) as info:
        load_vehicle(path)
    assert info.value.field == str(path)
    assert str(path) in str(info.value)
    assert "not valid TOML" in str(info.value) and "line 1" in str(info.value)


def test_a_nonsymmetric_damping_that_dissipates_is_accepted(tmp_path):
    """Linear damping need not be symmetric: only D + Dᵀ must be positive semi-definite."""
    D = np.diag([1.0, 2.0, 3.0, 0.1, 1.0, 1.0])
    D[1, 5], D[5, 1] = 0.5, -0.5  # a skew part does no work
    path = write_vehicle(tmp_path, (LINK_B, LINK_B + f"linear_damping = {D.tolist()}\n"))
    np.testing.assert_array_equal(load_vehicle(path).description.links[1].linear_damping, D)


def test_mounts_within_one_link_length_are_accepted(tmp_path):
    """A thruster may stick out of the hull (the AIAUV's surge thrusters do) by up to one link length."""
    path = write_vehicle(tmp_path, ("position_m = [0.2, 0.0, 0.0]", "position_m = [0.2, 0.0, 0.45]"))
    np.testing.assert_array_equal(load_vehicle(path).description.thrusters[0].position_m, (0.2, 0.0, 0.45))


def test_describe_of_a_nan_vehicle_is_a_config_error(tmp_path, capsys):
    """Issue #12, item 14: ``uvms describe`` printed [nan nan nan] and exited 0."""
    from uvms.cli import main

    path = write_vehicle(tmp_path, (DIRECTION, "direction = [nan, nan, nan]"))
    assert main(["describe", str(path)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.strip().splitlines() == [
        "uvms describe: configuration error: thrusters[0].direction[0]: got nan (allowed: a finite number)"]


@pytest.mark.parametrize("line", ["direction = [nan, 1.0, 0.0]", "position_m = [0.2, nan, 0.0]"])
def test_a_scenario_with_a_nan_thruster_is_a_config_error(tmp_path, capsys, line):
    """Issue #12, item 14: a NaN thruster direction or position ended in ``LinAlgError: SVD did not converge``."""
    from uvms.cli import main

    old = DIRECTION if line.startswith("direction") else "position_m = [0.2, 0.0, 0.0]"
    path = write_vehicle(tmp_path, (old, line))
    out = tmp_path / "run"
    assert main(["dock", "--set", f"vehicle.name='{path}'", "--out", str(out), "--quiet", "--no-animation"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert ("thrusters[0].direction[0]" if "direction" in line else "thrusters[0].position_m[1]") in err
    assert not out.exists()


def test_config_error_is_a_value_error(tmp_path):
    path = write_vehicle(tmp_path, (LINK_B, LINK_B + "mass_kg = 0.0\n"))
    with pytest.raises(ValueError):
        load_vehicle(path)
