"""A custom task hierarchy for the hierarchical compliance controller, closed around the plant with RK4.

The hierarchy (highest priority first; the dimensions add up to nv = 14, the paper's Assumption 1):

  1. obstacle (1)  SphereDistanceTask: distance from the base to a point, regulated to a set-point 0.3 m farther away
  2. camera   (6)  CameraTask in pose-regulation mode: move the end-effector camera 0.2 m and turn it by 10°
  3. joints   (7)  JointTask without one joint (the joint the obstacle task "takes", as in the paper's eqs. 26-27),
                   holding the C-shape

Each level is an impedance: its natural inertia Λ_i, damping D_i and stiffness K_i, and no level disturbs the
acceleration of a higher one. The controller runs at 100 Hz (zero-order hold); the plant integrates with RK4 at
2 ms and, unlike the controller's model, carries quadratic drag. The generalized force τ is applied directly
(no thruster allocation here: see examples/03 for the full docking scenario).

Run:  python examples/02_custom_hierarchy.py
"""

from __future__ import annotations

import numpy as np

from uvms import dynamics, load_vehicle
from uvms.control import (
    CameraTask,
    HierarchicalComplianceController,
    JointTask,
    Level,
    SphereDistanceTask,
    TaskReference,
    decompose,
)
from uvms.dynamics.integrator import rk4_step
from uvms.spatial import rotation_about_axis

DURATION_S = 12.0
CONTROL_PERIOD_S = 0.01
DT_S = 0.002


def main() -> None:
    model = load_vehicle("aiauv")  # the controller's model: linear damping only
    plant = load_vehicle("aiauv", quadratic_drag=True)  # the "real" vehicle

    # start in the C-shape, at rest
    theta_C = np.radians([45.0, 0.0, 45.0, 0.0, 45.0, 0.0, 45.0, 0.0])
    q = model.neutral_configuration()
    q[7:] = theta_C
    zeta = np.zeros(model.nv)

    # --- the tasks and their references ----------------------------------------------------------------------
    point_m = (q[0] - 1.0, q[1] - 0.5, q[2] + 0.3)  # a point near the base
    sphere = SphereDistanceTask(name="obstacle", center_m=point_m, radius_m=0.2)
    distance_ref = sphere.value(model, q) + 0.3  # back away by 0.3 m

    camera = CameraTask()
    T_start = dynamics.frame_pose(model, q, "camera")
    T_goal = T_start.copy()
    T_goal[:3, 3] += [0.0, 0.2, 0.0]  # 0.2 m to starboard
    T_goal[:3, :3] = T_start[:3, :3] @ rotation_about_axis(np.array([0.0, 0.0, 1.0]), np.radians(10.0))

    # which joint may the joint task give up? the one that keeps the hierarchy best conditioned (largest
    # smallest singular value σ_min of its levels, docs/controller.md §2); a poor choice makes it algorithmically singular
    full = JointTask(n_joints=model.n_joints)
    M = dynamics.mass_matrix(model, q)
    above = [sphere.jacobian(model, q), camera.jacobian(model, q)]
    sigma = {k: decompose(M, above + [full.without(k).jacobian(model, q)]).sigma_min.min() for k in full.joints}
    dropped = max(sigma, key=sigma.get)
    joints = full.without(dropped)
    print("σ_min of the hierarchy by dropped joint: " + ", ".join(f"{k + 1}: {s:.3f}" for k, s in sigma.items()))
    print(f"the joint task gives up joint {dropped + 1}")

    controller = HierarchicalComplianceController(model, [
        Level(sphere, stiffness=150.0, damping=250.0),  # K [N/m], D [N s/m]
        Level(camera, stiffness=[200.0] * 3 + [40.0] * 3, damping=[300.0] * 3 + [60.0] * 3),
        Level(joints, stiffness=30.0, damping=40.0),  # K_θ [N m/rad], D_θ [N m s/rad]
    ])
    references = {
        "obstacle": TaskReference(position=np.array([distance_ref]), velocity=np.zeros(1), acceleration=np.zeros(1)),
        "camera": TaskReference(position=T_goal, velocity=np.zeros(6), acceleration=np.zeros(6)),
        "joints": TaskReference(position=joints.select(theta_C), velocity=np.zeros(7), acceleration=np.zeros(7)),
    }

    # --- the closed loop: τ held over a control period, RK4 substeps of the plant ------------------------------
    substeps = round(CONTROL_PERIOD_S / DT_S)
    print(f"\n{'t [s]':>5}  {'|distance error| [m]':>20}  {'|camera position error| [m]':>27}  "
          f"{'|camera angle error| [deg]':>26}  {'|joint error| [deg]':>19}")
    errors = []
    for k in range(round(DURATION_S / CONTROL_PERIOD_S) + 1):
        t = k * CONTROL_PERIOD_S
        out = controller.compute(t, q, zeta, references)
        x_cam = out.level("camera", "task_error")  # [R_cᵀ(p_c − p_d); log(R_dᵀR_c)]
        row = (abs(out.level("obstacle", "task_error")[0]), np.linalg.norm(x_cam[:3]),
               np.degrees(np.linalg.norm(x_cam[3:])), np.degrees(np.linalg.norm(out.level("joints", "task_error"))))
        errors.append(row)
        if k % 150 == 0:
            print(f"{t:5.1f}  {row[0]:20.4f}  {row[1]:27.4f}  {row[2]:26.3f}  {row[3]:19.3f}")
        for _ in range(substeps):
            q, zeta = rk4_step(plant, q, zeta, out.tau, DT_S)

    first, last = errors[0], errors[-1]
    peak_joint = max(row[3] for row in errors)
    print(f"\nafter {DURATION_S:g} s: distance error {first[0]:.3g} → {last[0]:.2g} m, camera position "
          f"{first[1]:.3g} → {last[1]:.2g} m, camera angle {first[2]:.3g} → {last[2]:.2g} deg;")
    print(f"the joint task, lowest in priority, gave way while the tasks above moved the vehicle "
          f"(up to {peak_joint:.1f} deg) and is back to {last[3]:.2g} deg")
    assert all(b < 0.05 * a for a, b in zip(first[:3], last[:3])), "the regulated tasks did not converge"
    assert last[3] < 0.2 * peak_joint, "the joint task did not return to the C-shape"


if __name__ == "__main__":
    main()
