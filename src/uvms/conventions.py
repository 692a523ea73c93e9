"""Frames, orderings and units: the one place that defines them.

Frames
    * Inertial frame: NED (x north, y east, z down); gravity acts along +z.
    * Body frames: origin at the link's proximal joint, x along the link, y to starboard, z down at zero joint
      angles. At zero angles every body frame is parallel to the base frame.
    * Camera frame: z along the optical axis, x to the right of the image, y down the image.

Orderings
    * Configuration ``q = [p (3), quaternion (4, w first), theta (n)]``; ``nq = 7 + n``. ``p`` is the base origin
      in the inertial frame, the quaternion rotates base-frame vectors into the inertial frame (``R_world_base``).
    * Velocity ``zeta = [v (3), omega (3), theta_dot (n)]``; ``nv = 6 + n``. ``(v, omega)`` is the base twist in
      the base frame.
    * Twists and wrenches are (linear, angular).
    * Generalized force ``tau`` (nv) = base wrench in the base frame + joint torques.
    * Actuator command ``u`` = thruster forces (n_thrusters) + joint torques (n_joints).

Units
    SI and radians inside. Degrees only in configuration fields named ``*_deg`` and on plot axes. Names carry
    the unit where it is not obvious: ``max_thrust_N``, ``dt_control_s``.

Euler angles (roll, pitch, yaw; ZYX) are used only for input and reporting.
"""

from __future__ import annotations

GRAVITY_M_S2 = 9.81
"""Standard gravity, acting along +z of the NED inertial frame."""

SEAWATER_DENSITY_KG_M3 = 1026.0
"""Default fluid density."""

BASE_POSITION = slice(0, 3)
BASE_QUATERNION = slice(3, 7)
BASE_LINEAR_VELOCITY = slice(0, 3)
BASE_ANGULAR_VELOCITY = slice(3, 6)
BASE_TWIST = slice(0, 6)
N_BASE_Q = 7
N_BASE_V = 6
