"""A readable description of a vehicle: what ``uvms describe`` prints."""

from __future__ import annotations

import math

import numpy as np

from uvms.model.vehicle import load_vehicle


def describe_vehicle(name_or_path: str = "aiauv") -> str:
    model = load_vehicle(name_or_path)
    d = model.description
    rho = d.fluid_density_kg_m3
    lines = [f"vehicle {d.name!r}: {d.description}", f"  source: {d.source}",
             (f"  {model.n_bodies} bodies, {model.n_joints} joints, nq = {model.nq}, nv = {model.nv}, "
             f"{model.n_thrusters} thrusters; fluid density {rho:g} kg/m^3, g = {d.gravity_m_s2:g} m/s^2"), ""]
    lines.append(f"  {'link':<12} {'L [m]':>6} {'r [m]':>6} {'m [kg]':>8} {'V [m^3]':>9} {'rhoV-m [kg]':>11} "
                 f"{'A11':>6} {'A22':>7} {'A33':>7} {'A55':>7} {'A66':>7}  CG [m]")
    for link in d.links:
        A = link.added_mass
        lines.append(
            f"  {link.name:<12} {link.length_m:>6.3f} {link.radius_m:>6.3f} {link.mass_kg:>8.3f} "
            f"{link.displaced_volume_m3:>9.5f} {rho * link.displaced_volume_m3 - link.mass_kg:>11.3f} "
            f"{A[0, 0]:>6.2f} {A[1, 1]:>7.2f} {A[2, 2]:>7.2f} {A[4, 4]:>7.3f} {A[5, 5]:>7.3f}  "
            f"{np.array2string(link.cog_m, precision=3)}")
    total_mass = model.total_mass_kg()
    total_volume = sum(link.displaced_volume_m3 for link in d.links)
    added = sum(link.added_mass[1, 1] for link in d.links)
    lines += [(f"  total: length {sum(lk.length_m for lk in d.links):.3f} m, mass {total_mass:.2f} kg, "
              f"displacement {rho * total_volume:.2f} kg, lateral added mass {added:.2f} kg"), ""]
    lines.append(f"  {'joint':<8} {'parent':<12} {'child':<12} {'axis':<16} {'offset [m]':<22} {'|tau| [Nm]':>10}"
                 f" {'limits [deg]':>16}")
    for joint in d.joints:
        lo, hi = (math.degrees(a) for a in joint.angle_limits_rad)
        lines.append(f"  {joint.name:<8} {d.links[joint.parent].name:<12} {d.links[joint.child].name:<12} "
                     f"{np.array2string(joint.axis, precision=2):<16} {np.array2string(joint.offset_m, precision=3):<22} "
                     f"{joint.torque_limit_Nm:>10.1f} {f'[{lo:.0f}, {hi:.0f}]':>16}")
    lines.append("")
    lines.append(f"  {'thruster':<20} {'link':<8} {'position [m]':<24} {'direction':<18} {'|f| [N]':>8}")
    for t in d.thrusters:
        lines.append(f"  {t.name:<20} {d.links[t.link].name:<8} {np.array2string(t.position_m, precision=3):<24} "
                     f"{np.array2string(t.direction, precision=2):<18} {t.max_thrust_N:>8.1f}")
    lines += ["", f"  {'shape':<16} {'link':<12} {'kind':<8} {'size [m]':<28} {'centre [m]':<22}"]
    for shape in d.shapes:
        size = ", ".join(f"{k.removesuffix('_m')} {v:.3g}" if not isinstance(v, tuple) else
                         f"{k.removesuffix('_m')} {np.array2string(np.array(v), precision=3)}"
                         for k, v in vars(shape.shape).items())
        lines.append(f"  {shape.name:<16} {d.links[shape.link].name:<12} {type(shape.shape).__name__.lower():<8} "
                     f"{size:<28} {np.array2string(shape.position_m, precision=3):<22}")
    if d.camera is not None:
        c = d.camera
        lines += ["", (f"  camera on {d.links[c.link].name} at {np.array2string(c.position_m, precision=3)} m, "
                  f"{c.width_px}x{c.height_px} px, f = ({c.fx_px:g}, {c.fy_px:g}) px, c = ({c.cx_px:g}, {c.cy_px:g}) px, "
                  f"optical axis (link frame) {np.array2string(c.rotation[:, 2], precision=2)}")]
    return "\n".join(lines)
