"""Write the packaged BlueROV2 Heavy + Reach Alpha 5 URDF (src/uvms/model/data/bluerov2-heavy-alpha5.urdf).

The vehicle's numbers are published (von Benzon et al. 2022, the thruster geometry of the Heavy, the T200
data, the Alpha 5's datasheet); the arm's hydrodynamics are estimates made here, by the formulas below, from the
datasheet's link volumes and the arm's kinematics. Run ``python tools/make_bluerov2_alpha5.py`` after changing a
number; ``tests/model/test_bluerov2.py`` checks that the packaged file is this script's output.

Frames: the URDF is FLU (REP 103); uvms turns it to FRD when it loads it. Every link's matrices below are about
the link origin, in its FLU axes, in uvms's positive convention; the UUV Simulator block wants them in FRD, as
UUV Simulator evaluates them (T A T with T = diag(1, -1, -1, 1, -1, -1)), with damping as negative derivatives.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

OUT = Path(__file__).resolve().parents[1] / "src" / "uvms" / "model" / "data" / "bluerov2-heavy-alpha5.urdf"
RHO = 1000.0  # kg/m^3: a test tank (the override file's fluid_density_kg_m3 sets sea water)
T6 = np.diag([1.0, -1.0, -1.0, 1.0, -1.0, -1.0])

# --- the arm: kinematics (joint origins and axes of the Alpha 5 in the arm's own frames, FLU) -----------------
# (name, parent, child, xyz, rpy, axis, limits [rad], effort [N m])
ARM_JOINTS = [
    ("axis_e", "arm_base", "arm_link1", (0.0, 0.0, 0.014), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, 6.3), 9.0),
    ("axis_d", "arm_link1", "arm_link2", (-0.02, 0.0, 0.033), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 3.8), 9.0),
    ("axis_c", "arm_link2", "arm_link3", (-0.04, 0.0, -0.1453), (0.0, 0.0, math.pi), (0.0, 1.0, 0.0), (0.0, 3.5),
     9.0),
    ("axis_b", "arm_link3", "arm_link4", (0.02, 0.0, 0.033), (0.0, 0.0, 2.09439), (0.0, 0.0, -1.0), (0.0, 6.2), 9.0),
]
JAW_XYZ = (0.0, 0.0, 0.09975)  # arm_link4 -> jaw base (the tool centre of the standard jaws)

# Each arm link as a solid along its segment: (link, segment end in its frame [m], mass [kg], volume [m^3],
# principal moments about the centre [kg m^2]: about the segment, then the two across it).
# Masses, volumes and moments: the Alpha 5 datasheet (links 0-4); where each sits: our estimate (the datasheet's
# frames are its DH frames, cut differently from these links).
ARM_LINKS = [
    ("arm_base", (-0.1048, 0.0, 0.0), 0.234, 0.157e-3, (45.0e-6, 393.9e-6, 398.0e-6)),
    ("arm_link1", (-0.02, 0.0, 0.033), 0.161, 0.032e-3, (44.0e-6, 109.5e-6, 122.4e-6)),
    ("arm_link2", (-0.04, 0.0, -0.1453), 0.380, 0.218e-3, (82.7e-6, 847.1e-6, 868.5e-6)),
    ("arm_link3", (0.02, 0.0, 0.033), 0.142, 0.032e-3, (40.7e-6, 63.6e-6, 75.2e-6)),
    ("arm_link4", JAW_XYZ, 0.355, 0.134e-3, (62.6e-6, 615.9e-6, 625.3e-6)),
]
JAW = dict(mass=0.133, volume=0.02e-3, size=(0.04, 0.06, 0.06), com=(0.0, 0.0, 0.03))  # estimates (see the file)

C_CROSS, C_AXIAL, AXIAL_ADDED = 1.1, 1.0, 0.1  # estimates: cross-flow and axial drag coefficients, axial C_A


def axes(u):
    """Orthonormal (u, e1, e2) with e1 ⟂ u in the plane of u and y when possible."""
    u = np.asarray(u, float) / np.linalg.norm(u)
    e2 = np.array([0.0, 1.0, 0.0]) if abs(u[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    e1 = np.cross(e2, u)
    e1 /= np.linalg.norm(e1)
    return u, e1, np.cross(u, e1)


def twist_map(p):
    S = np.array([[0, -p[2], p[1]], [p[2], 0, -p[0]], [-p[1], p[0], 0]], float)
    X = np.eye(6)
    X[:3, 3:] = -S
    return X


def arm_link(segment, mass, volume, moments):
    """Inertial and hydrodynamic estimates of one arm link (FLU, about its origin)."""
    seg = np.asarray(segment, float)
    L = float(np.linalg.norm(seg))
    centre = 0.5 * seg
    u, e1, e2 = axes(seg)
    inertia = moments[0] * np.outer(u, u) + moments[1] * np.outer(e1, e1) + moments[2] * np.outer(e2, e2)
    r = math.sqrt(volume / (math.pi * L))  # the radius of a cylinder of the datasheet volume over the segment
    # added mass about the centre in the (u, e1, e2) frame: slender body, C_A = 1 across, AXIAL_ADDED along
    ma = RHO * volume
    A_c = np.diag([AXIAL_ADDED * ma, ma, ma, 0.0, ma * L * L / 12.0, ma * L * L / 12.0])
    R = np.column_stack([u, e1, e2])
    Rb = np.zeros((6, 6))
    Rb[:3, :3] = Rb[3:, 3:] = R
    A_centre = Rb @ A_c @ Rb.T
    X = twist_map(centre)  # origin twist -> centre twist (parallel axes)
    added = X.T @ A_centre @ X
    # per-DOF quadratic drag about the origin, in the link axes: across k L with k = 1/2 rho C_D 2r; along
    # 1/2 rho C_x pi r^2; rotation across the segment k L^4 / 4 (the strip integral from the origin)
    k = 0.5 * RHO * C_CROSS * 2.0 * r
    d_u, d_across, d_rot = 0.5 * RHO * C_AXIAL * math.pi * r * r, k * L, k * L**4 / 4.0
    lin = d_u * np.abs(u) ** 2 + d_across * (1.0 - np.abs(u) ** 2)
    ang = d_rot * (1.0 - np.abs(u) ** 2)
    return dict(com=centre, inertia=inertia, volume=volume, cob=centre, added=added,
                quadratic=np.concatenate([lin, ang]), length=L, radius=r)


def fmt(values, digits=10):
    return " ".join(f"{float(v):.{digits}g}" for v in np.ravel(values))


def inertial(mass, com, inertia, indent="    "):
    I = inertia
    return (f'{indent}<inertial>\n{indent}  <origin xyz="{fmt(com)}" rpy="0 0 0"/>\n'
            f'{indent}  <mass value="{mass:g}"/>\n'
            f'{indent}  <inertia ixx="{I[0, 0]:.6g}" ixy="{I[0, 1]:.6g}" ixz="{I[0, 2]:.6g}" iyy="{I[1, 1]:.6g}" '
            f'iyz="{I[1, 2]:.6g}" izz="{I[2, 2]:.6g}"/>\n{indent}</inertial>\n')


def collision(name, origin_xyz, rpy, geometry, indent="    "):
    return "".join(f'{indent}<{tag} name="{name}">\n{indent}  <origin xyz="{fmt(origin_xyz)}" rpy="{fmt(rpy)}"/>\n'
                   f'{indent}  <geometry>{geometry}</geometry>\n{indent}</{tag}>\n' for tag in ("visual", "collision"))


def cylinder_rpy(u):
    """rpy of a frame whose z axis is u (for a cylinder along the segment)."""
    u = np.asarray(u, float) / np.linalg.norm(u)
    pitch = math.atan2(u[0], u[2]) if abs(u[1]) < 1e-12 else None
    assert pitch is not None  # every segment lies in its link's xz plane
    return (0.0, pitch, 0.0)


def uuv_link(name, volume, cob_rel, added_flu, lin_flu, quad, comment, indent="      "):
    A = T6 @ added_flu @ T6
    D = T6 @ lin_flu @ T6
    return (f'{indent}<!-- {comment} -->\n{indent}<link name="{name}">\n'
            f'{indent}  <neutrally_buoyant>0</neutrally_buoyant>\n{indent}  <volume>{volume:.6g}</volume>\n'
            f'{indent}  <center_of_buoyancy>{fmt(cob_rel)}</center_of_buoyancy>\n'
            f'{indent}  <hydrodynamic_model>\n{indent}    <type>fossen</type>\n'
            f'{indent}    <added_mass>{fmt(A, 8)}</added_mass>\n'
            f'{indent}    <linear_damping>{fmt(-np.diag(D) if not (D - np.diag(np.diag(D))).any() else -D, 8)}'
            f'</linear_damping>\n'
            f'{indent}    <quadratic_damping>{fmt(-np.asarray(quad), 8)}</quadratic_damping>\n'
            f'{indent}  </hydrodynamic_model>\n{indent}</link>\n')


# --- the vehicle: the BlueROV2 Heavy -----------------------------------------------------------------------------
VEHICLE = dict(mass=13.5, inertia=np.diag([0.26, 0.23, 0.37]), volume=0.0134,
               cob_flu=(0.0, 0.0, 0.01),  # r_B = (0, 0, -0.01) NED: 1 cm above the centre of gravity
               added=np.diag([6.3567, 7.1206, 18.6863, 0.1858, 0.1348, 0.2215]),
               linear=np.diag([13.7, 0.0, 33.0, 0.0, 0.8, 0.0]),
               quadratic=np.array([141.0, 217.0, 190.0, 1.192, 0.470, 1.500]),
               size=(0.4571, 0.5750, 0.2539))
# 8 x T200 (FLU position, FLU direction of positive thrust); horizontals at 45 deg, verticals up
S = math.sqrt(0.5)
THRUSTERS = [
    ("thruster1", (0.14, -0.092, 0.0), (-S, -S, 0.0)), ("thruster2", (0.14, 0.092, 0.0), (-S, S, 0.0)),
    ("thruster3", (-0.15, -0.092, 0.0), (S, -S, 0.0)), ("thruster4", (-0.15, 0.092, 0.0), (S, S, 0.0)),
    ("thruster5", (0.118, -0.215, 0.064), (0.0, 0.0, -1.0)), ("thruster6", (0.118, 0.215, 0.064), (0.0, 0.0, -1.0)),
    ("thruster7", (-0.118, -0.215, 0.064), (0.0, 0.0, -1.0)),
    ("thruster8", (-0.118, 0.215, 0.064), (0.0, 0.0, -1.0)),
]
T200_FORWARD_N, T200_REVERSE_N = 5.245 * 9.80665, 4.069 * 9.80665  # 16 V: 5.245 kgf and 4.069 kgf
MOUNT_XYZ_FLU, MOUNT_RPY = (0.19, 0.0, -0.12), (math.pi, 0.0, 0.0)  # below the bow, the arm hanging down
CAMERA_XYZ = (0.03, 0.0, 0.06)  # on arm_link4, beside the forearm, looking along its z (the tool axis)


def build() -> str:
    v = VEHICLE
    out = ['<?xml version="1.0"?>\n',
           ("<!-- BlueROV2 Heavy with a Reach Alpha 5 arm: a uvms description written from published numbers\n"
           "     (this file is the output of tools/make_bluerov2_alpha5.py; edit that script, not this file).\n"
           "     Frames: URDF (FLU: x forward, y left, z up); uvms turns them to FRD when it loads the file.\n"
           "     Sources:\n"
           "     [vB] von Benzon, Sorensen, Uth, Jouffroy, Liniger, Pedersen, An Open-Source Benchmark Simulator:\n"
           "          Control of a BlueROV2 Underwater Robot, J. Mar. Sci. Eng. 10(12):1898, 2022,\n"
           "          doi:10.3390/jmse10121898 (the BlueROV2 Heavy, identified in a tank).\n"
           "     [BR] Blue Robotics, BlueROV2 Heavy configuration (8 x T200: 4 horizontal at 45 deg, 4 vertical); the\n"
           "          thruster positions and directions of the BlueROV2 Heavy model of the open-source 'blue'\n"
           "          project (Robotic Decision Making Lab, Oregon State University).\n"
           "     [T200] Blue Robotics, T200 Public Performance Data 10-20 V, September 2019 (at 16 V: 5.245 kgf\n"
           "          forward at 1900 us, 4.069 kgf reverse at 1100 us).\n"
           "     [A5] Reach Robotics, Alpha 5 datasheet: link masses, principal moments, buoyancy volumes; the\n"
           "          arm's joint origins and axes (they agree with the datasheet's DH parameters: 46.2 mm base\n"
           "          height, 20 mm offsets, 150.7 mm upper arm); effort 9 N m.\n"
           "     [est] uvms estimates (tools/make_bluerov2_alpha5.py): the arm links' centres and hydrodynamics\n"
           "          (slender cylinders of the datasheet volume along each link: C_A = 1 across, 0.1 along;\n"
           "          C_D = 1.1 across, 1.0 along), the jaw, the mount, the camera. -->\n"),
           '<robot name="bluerov2-heavy-alpha5">\n']
    # vehicle body
    out.append('  <!-- the BlueROV2 Heavy: m = 13.5 kg, I = diag(0.26, 0.23, 0.37) kg m^2 about the CG, r_G = 0\n'
               '       [vB]; collision box 457.1 x 575.0 x 253.9 mm (the overall size) -->\n')
    out.append('  <link name="base_link">\n' + inertial(v["mass"], (0, 0, 0), v["inertia"])
               + collision("hull", (0, 0, 0), (0, 0, 0), f'<box size="{fmt(v["size"])}"/>') + "  </link>\n")
    # arm
    out.append('  <!-- the arm mount below the bow: (0.19, 0, 0.12) m FRD = (0.19, 0, -0.12) FLU, rolled by pi so\n'
               '       the arm hangs down [est] -->\n')
    out.append(f'  <joint name="arm_mount" type="fixed">\n    <parent link="base_link"/>\n    <child link="arm_base"/>\n'
               f'    <origin xyz="{fmt(MOUNT_XYZ_FLU)}" rpy="{fmt(MOUNT_RPY, 17)}"/>\n  </joint>\n')
    estimates = {}
    for name, segment, mass, volume, moments in ARM_LINKS:
        e = arm_link(segment, mass, volume, moments)
        estimates[name] = e
        u = np.asarray(segment) / e["length"]
        if e["length"] >= 2 * e["radius"]:
            geometry = f'<cylinder radius="{e["radius"]:.4g}" length="{e["length"]:.4g}"/>'
            rpy = cylinder_rpy(u)
        else:
            geometry = f'<box size="{fmt([2 * e["radius"], 2 * e["radius"], e["length"]], 4)}"/>'
            rpy = cylinder_rpy(u)
        out.append(f'  <!-- {name}: {mass:g} kg, {volume * 1e3:g} L, principal moments {fmt(np.array(moments) * 1e6, 4)}'
                   f' kg mm^2 [A5]; centre at the middle of the segment to {fmt(segment)} m [est] -->\n')
        out.append(f'  <link name="{name}">\n' + inertial(mass, e["com"], e["inertia"])
                   + collision(name, e["com"], rpy, geometry) + "  </link>\n")
    for name, parent, child, xyz, rpy, axis, (lo, hi), effort in ARM_JOINTS:
        out.append(f'  <joint name="{name}" type="revolute">\n    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
                   f'    <origin xyz="{fmt(xyz)}" rpy="{fmt(rpy, 17)}"/>\n    <axis xyz="{fmt(axis)}"/>\n'
                   f'    <limit lower="{lo:g}" upper="{hi:g}" effort="{effort:g}" velocity="0.5"/>\n  </joint>\n')
    jaw_inertia = JAW["mass"] / 12.0 * np.diag([JAW["size"][1] ** 2 + JAW["size"][2] ** 2,
                                                JAW["size"][0] ** 2 + JAW["size"][2] ** 2,
                                                JAW["size"][0] ** 2 + JAW["size"][1] ** 2])
    out.append('  <!-- the jaw (a fixed tool frame at the tool centre of the standard jaws [A5]): 0.133 kg (body 0.023\n'
               '       kg and two 0.055 kg fingers, as the open-source alpha description lumps them), 0.02 L, a\n'
               '       40 x 60 x 60 mm box [est] -->\n')
    out.append(f'  <joint name="jaw_mount" type="fixed">\n    <parent link="arm_link4"/>\n    <child link="jaw"/>\n'
               f'    <origin xyz="{fmt(JAW_XYZ)}" rpy="0 0 0"/>\n  </joint>\n')
    out.append('  <link name="jaw">\n' + inertial(JAW["mass"], JAW["com"], jaw_inertia)
               + collision("jaw", JAW["com"], (0, 0, 0), f'<box size="{fmt(JAW["size"])}"/>') + "  </link>\n")
    out.append('  <!-- the wrist camera: an optical frame (z along the tool axis, ROS convention) beside the forearm\n'
               '       [est]; its intrinsics are in bluerov2-heavy-alpha5.toml -->\n')
    out.append(f'  <joint name="wrist_camera_joint" type="fixed">\n    <parent link="arm_link4"/>\n'
               f'    <child link="wrist_camera_optical"/>\n    <origin xyz="{fmt(CAMERA_XYZ)}" rpy="0 0 0"/>\n'
               f'  </joint>\n  <link name="wrist_camera_optical"/>\n')
    # thrusters
    out.append("  <!-- 8 x T200 [BR]: continuous joints whose axis is the direction of positive thrust; limits in the\n"
               "       TOML file beside this one [T200] -->\n")
    for name, xyz, direction in THRUSTERS:
        out.append(f'  <joint name="{name}" type="continuous">\n    <parent link="base_link"/>\n'
                   f'    <child link="{name}_propeller"/>\n    <origin xyz="{fmt(xyz)}" rpy="0 0 0"/>\n'
                   f'    <axis xyz="{fmt(direction)}"/>\n  </joint>\n  <link name="{name}_propeller"/>\n')
    # hydrodynamics (UUV Simulator)
    out.append(f'  <gazebo>\n    <plugin name="uuv_plugin" filename="libuuv_underwater_object_ros_plugin.so">\n'
               f'      <fluid_density>{RHO:g}</fluid_density>\n'
               f'      <flow_velocity_topic>hydrodynamics/current_velocity</flow_velocity_topic>\n')
    out.append(uuv_link("base_link", v["volume"], v["cob_flu"], v["added"], v["linear"], v["quadratic"],
                        "[vB]: V = 0.0134 m^3, r_B 1 cm above r_G; added mass 6.3567 7.1206 18.6863 0.1858 0.1348 "
                        "0.2215; linear damping 13.7 0 33.0 0 0.8 0; quadratic 141 217 190 1.192 0.470 1.500 "
                        "(written as Fossen derivatives)"))
    for name, *_ in ARM_LINKS:
        e = estimates[name]
        fixed = name == "arm_base"  # rigid on the vehicle, in its wake: its drag is left to the vehicle's [est]
        out.append(uuv_link(name, e["volume"], np.zeros(3), e["added"], np.zeros((6, 6)),
                            np.zeros(6) if fixed else e["quadratic"],
                            f"{name}: volume [A5], buoyancy at the centre of mass, added mass "
                            + ("[est], no drag of its own (it sits in the vehicle's wake)" if fixed else
                               "and drag [est]")))
    out.append(uuv_link("jaw", JAW["volume"], np.zeros(3), np.diag([RHO * JAW["volume"]] * 3 + [0.0] * 3),
                        np.zeros((6, 6)), np.zeros(6), "jaw: 0.02 L, added mass rho V [est]; its drag is part of "
                        "arm_link4's estimate"))
    out.append("    </plugin>\n  </gazebo>\n")
    for name, *_ in THRUSTERS:
        out.append(f'  <gazebo>\n    <plugin name="{name}_thruster" filename="libuuv_thruster_ros_plugin.so">\n'
                   f'      <linkName>{name}_propeller</linkName>\n      <jointName>{name}</jointName>\n'
                   f'      <dynamics><type>ZeroOrder</type></dynamics>\n'
                   f'      <conversion><type>Basic</type><rotorConstant>1.0</rotorConstant></conversion>\n'
                   f'    </plugin>\n  </gazebo>\n')
    out.append("</robot>\n")
    return "".join(out)


if __name__ == "__main__":
    text = build()
    if "--check" in sys.argv:
        sys.exit(0 if OUT.read_text() == text else 1)
    OUT.write_text(text)
    print(f"wrote {OUT}")
