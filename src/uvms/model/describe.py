"""A readable description of a vehicle: what ``uvms describe`` prints (a table, or JSON with ``--json``)."""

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
        size = (f"{link.length_m:>6.3f} {link.radius_m:>6.3f}" if link.kind == "cylinder" else f"{'body':>6} {'':>6}")
        lines.append(
            f"  {link.name:<12} {size} {link.mass_kg:>8.3f} "
            f"{link.displaced_volume_m3:>9.5f} {rho * link.displaced_volume_m3 - link.mass_kg:>11.3f} "
            f"{A[0, 0]:>6.2f} {A[1, 1]:>7.2f} {A[2, 2]:>7.2f} {A[4, 4]:>7.3f} {A[5, 5]:>7.3f}  "
            f"{np.array2string(link.cog_m, precision=3)}")
    total_mass = model.total_mass_kg()
    total_volume = sum(link.displaced_volume_m3 for link in d.links)
    added = sum(link.added_mass[1, 1] for link in d.links)
    lines += [(f"  total: mass {total_mass:.2f} kg, "
              f"displacement {rho * total_volume:.2f} kg, lateral added mass {added:.2f} kg"), ""]
    lines.append(f"  {'joint':<8} {'parent':<12} {'child':<12} {'axis':<16} {'offset [m]':<22} {'|tau| [Nm]':>10}"
                 f" {'limits [deg]':>16}")
    for joint in d.joints:
        lo, hi = (math.degrees(a) for a in joint.angle_limits_rad)
        lines.append(f"  {joint.name:<8} {d.links[joint.parent].name:<12} {d.links[joint.child].name:<12} "
                     f"{np.array2string(joint.axis, precision=2):<16} {np.array2string(joint.offset_m, precision=3):<22} "
                     f"{joint.torque_limit_Nm:>10.1f} {f'[{lo:.0f}, {hi:.0f}]':>16}")
    lines.append("")
    lines.append(f"  {'thruster':<20} {'link':<8} {'position [m]':<24} {'direction':<18} {'f max [N]':>9} "
                 f"{'f min [N]':>9} {'T [s]':>6}")
    for t in d.thrusters:
        lines.append(f"  {t.name:<20} {d.links[t.link].name:<8} {np.array2string(t.position_m, precision=3):<24} "
                     f"{np.array2string(t.direction, precision=2):<18} {t.max_thrust_N:>9.1f} "
                     f"{-t.reverse_limit_N:>9.1f} {t.time_constant_s:>6.3f}")
    lines += ["", f"  {'shape':<16} {'link':<12} {'kind':<8} {'size [m]':<28} {'centre [m]':<22}"]
    for shape in d.shapes:
        size = ", ".join(f"{k.removesuffix('_m')} {v:.3g}" if not isinstance(v, tuple) else
                         f"{k.removesuffix('_m')} {np.array2string(np.array(v), precision=3)}"
                         for k, v in vars(shape.shape).items())
        lines.append(f"  {shape.name:<16} {d.links[shape.link].name:<12} {type(shape.shape).__name__.lower():<8} "
                     f"{size:<28} {np.array2string(shape.position_m, precision=3):<22}")
    for frame in d.frames:
        lines.append(f"  frame {frame.name!r} on {d.links[frame.link].name} at "
                     f"{np.array2string(frame.position_m, precision=3)} m")
    if d.camera is not None:
        c = d.camera
        lines += ["", (f"  camera on {d.links[c.link].name} at {np.array2string(c.position_m, precision=3)} m, "
                  f"{c.width_px}x{c.height_px} px, f = ({c.fx_px:g}, {c.fy_px:g}) px, c = ({c.cx_px:g}, {c.cy_px:g}) px, "
                  f"optical axis (link frame) {np.array2string(c.rotation[:, 2], precision=2)}")]
    return "\n".join(lines)


def neutral_link_poses(d) -> np.ndarray:
    """(n_bodies, 4, 4) T_base_link at zero joint angles: each joint's rotation and offset, composed."""
    T = np.tile(np.eye(4), (len(d.links), 1, 1))
    for joint in d.joints:  # parents come first
        T_parent_child = np.eye(4)
        T_parent_child[:3, :3], T_parent_child[:3, 3] = joint.rotation, joint.offset_m
        T[joint.child] = T[joint.parent] @ T_parent_child
    return T


def _list(a) -> list:
    return np.asarray(a, dtype=float).tolist()


def vehicle_summary(name_or_path: str = "aiauv") -> dict:
    """The resolved vehicle as plain data (``uvms describe --json``): links, joints, thrusters (positions and
    directions in their link frames and, at the neutral configuration, in the base frame), limits, the camera,
    the named frames and the collision shapes. Frames are uvms's (FRD, NED), SI units."""
    model = load_vehicle(name_or_path)
    d = model.description
    T = neutral_link_poses(d)
    names = model.link_names
    out = {
        "name": d.name, "description": d.description, "source": d.source, "nq": model.nq, "nv": model.nv,
        "fluid_density_kg_m3": d.fluid_density_kg_m3, "gravity_m_s2": d.gravity_m_s2,
        "total_mass_kg": model.total_mass_kg(),
        "displacement_kg": d.fluid_density_kg_m3 * sum(link.displaced_volume_m3 for link in d.links),
        "links": [{
            "name": link.name, "kind": link.kind, "mass_kg": link.mass_kg, "cog_m": _list(link.cog_m),
            "inertia_cog_kg_m2": _list(link.inertia_cog_kg_m2), "displaced_volume_m3": link.displaced_volume_m3,
            "cob_m": _list(link.cob_m), "added_mass": _list(link.added_mass),
            "linear_damping": _list(link.linear_damping), "quadratic_damping": _list(link.quadratic_damping),
            **({"length_m": link.length_m, "radius_m": link.radius_m,
                "cross_flow_drag_gain": link.cross_flow_drag_gain} if link.kind == "cylinder" else {}),
        } for link in d.links],
        "joints": [{
            "name": j.name, "parent": names[j.parent], "child": names[j.child], "axis": _list(j.axis),
            "offset_m": _list(j.offset_m), "rotation": _list(j.rotation), "torque_limit_Nm": j.torque_limit_Nm,
            "angle_limits_rad": list(j.angle_limits_rad),
        } for j in d.joints],
        "thrusters": [{
            "name": t.name, "link": names[t.link], "position_m": _list(t.position_m), "direction": _list(t.direction),
            "position_base_m": _list(np.linalg.solve(T[0], T[t.link] @ np.r_[t.position_m, 1.0])[:3]),
            "direction_base": _list(T[0][:3, :3].T @ T[t.link][:3, :3] @ t.direction),
            "max_thrust_N": t.max_thrust_N, "max_reverse_thrust_N": t.reverse_limit_N,
            "time_constant_s": t.time_constant_s,
        } for t in d.thrusters],
        "frames": [{"name": f.name, "link": names[f.link], "position_m": _list(f.position_m),
                    "rotation": _list(f.rotation)} for f in d.frames],
        "shapes": [{"name": s.name, "link": names[s.link], "kind": type(s.shape).__name__.lower(),
                    "parameters": {k: (list(v) if isinstance(v, tuple) else v) for k, v in vars(s.shape).items()},
                    "position_m": _list(s.position_m), "rotation": _list(s.rotation)} for s in d.shapes],
        "camera": None,
    }
    if d.camera is not None:
        c = d.camera
        out["camera"] = {"link": names[c.link], "position_m": _list(c.position_m), "rotation": _list(c.rotation),
                         "width_px": c.width_px, "height_px": c.height_px, "fx_px": c.fx_px, "fy_px": c.fy_px,
                         "cx_px": c.cx_px, "cy_px": c.cy_px}
    return out
