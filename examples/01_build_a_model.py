"""Build the AIAUV model and look at it: sizes, the mass matrix, free motion, and the effect of added mass.

The model is a frozen description of the vehicle (links, joints, thrusters, hydrodynamic coefficients); the
dynamics are free functions of (model, q, ζ) (docs/architecture.md, design rules: "model and data apart"):

    q = [p (3, NED), quaternion (4, w first), θ (8)]      ζ = [v (3, body), ω (3, body), θ̇ (8)]

Run:  python examples/01_build_a_model.py
"""

from __future__ import annotations

import numpy as np

from uvms import dynamics, load_vehicle
from uvms.model.vehicle import with_parameter_errors
from uvms.dynamics.integrator import simulate_free


def main() -> None:
    # --- 1. the model -----------------------------------------------------------------------------------------
    aiauv = load_vehicle("aiauv")  # added mass, linear damping, gravity and buoyancy: every default effect
    print(f"{aiauv!r}")
    print(f"  {aiauv.n_bodies} bodies, {aiauv.n_joints} joints, {aiauv.n_thrusters} thrusters, "
          f"nq = {aiauv.nq}, nv = {aiauv.nv}, dry mass {aiauv.total_mass_kg():.2f} kg")
    print(f"  thrust limits {aiauv.thrust_limits_N} N, joint torque limits {aiauv.joint_torque_limits_Nm} N m")

    # --- 2. the mass matrix in the C-shape of the docking scenario ---------------------------------------------
    q = aiauv.neutral_configuration()  # straight, level, at the origin
    q[7:] = np.radians([45.0, 0.0, 45.0, 0.0, 45.0, 0.0, 45.0, 0.0])
    M = dynamics.mass_matrix(aiauv, q)  # 14 × 14, added mass inside (never a lagged force)
    eig = np.linalg.eigvalsh(M)
    print(f"\nmass matrix M(θ): {M.shape}, symmetric: {np.allclose(M, M.T)}, "
          f"eigenvalues in [{eig.min():.4g}, {eig.max():.4g}] (all > 0: positive definite)")

    # --- 3. the added mass effect --------------------------------------------------------------------------------
    dry = load_vehicle("aiauv", added_mass=False)
    M_dry = dynamics.mass_matrix(dry, q)
    print("added mass: M with / without (the base's translational block, kg)")
    print(f"  diag M[0:3]      = {np.round(np.diag(M)[0:3], 2)}")
    print(f"  diag M_dry[0:3]  = {np.round(np.diag(M_dry)[0:3], 2)}")
    print(f"  largest eigenvalue {eig.max():.2f} vs {np.linalg.eigvalsh(M_dry).max():.2f} without added mass")

    # --- 4. rest: the vehicle is neutrally buoyant, so at rest it stays at rest -------------------------------
    dt, seconds = 0.01, 5.0
    steps = int(seconds / dt)
    zeta0 = np.zeros(aiauv.nv)
    tau0 = np.zeros(aiauv.nv)  # no thrust, no joint torque
    q_rest, zeta_rest = simulate_free(aiauv, q, zeta0, tau0, dt, steps)
    print(f"\nrest for {seconds:g} s: base moved {np.linalg.norm(q_rest[0:3] - q[0:3]):.2e} m, "
          f"|ζ| = {np.linalg.norm(zeta_rest):.2e}")

    # --- 5. free fall: a vehicle 10 % heavier than the water it displaces sinks ---------------------------------
    # (gravity pulls along +z in NED); added mass slows the start of the fall, damping caps the sinking speed.
    for label, model in (("with added mass", aiauv), ("without added mass", dry)):
        heavy = with_parameter_errors(model, mass=0.10)
        _, zeta1 = simulate_free(heavy, q, zeta0, tau0, dt, 1)  # one step: the initial acceleration
        q_end, zeta_end = simulate_free(heavy, q, zeta0, tau0, dt, steps)
        print(f"free fall {label:<19}: initial sink acceleration {zeta1[2] / dt:6.3f} m/s², "
              f"after {seconds:g} s sank {q_end[2] - q[2]:6.3f} m (heave speed {zeta_end[2]:.3f} m/s)")


if __name__ == "__main__":
    main()
