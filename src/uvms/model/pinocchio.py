"""Export a vehicle's rigid-body chain to Pinocchio (optional dependency: ``pip install pin``).

The twin has a free-flyer base and one unaligned revolute joint per uvms joint, with each link's rigid inertia
(no added mass, no hydrodynamics: Pinocchio's ``Inertia`` holds only rigid bodies). Pinocchio's free-flyer
velocity is the base twist in the base frame, linear first, as ours; its quaternion is stored w last.
The tests and ``bench/dynamics.py`` use it as the independent rigid-body reference.
"""

from __future__ import annotations

import numpy as np

from uvms.model.description import VehicleDescription


def pinocchio_model(description: VehicleDescription, gravity_m_s2=(0.0, 0.0, 0.0)):
    """(pinocchio.Model, joint_ids) of the chain; ``joint_ids[b]`` is the Pinocchio joint moving uvms body b.
    ``gravity_m_s2`` is the gravity vector in the inertial frame (NED: (0, 0, +g))."""
    import pinocchio as pin

    model = pin.Model()
    joint_ids = []
    for b, link in enumerate(description.links):
        if b == 0:
            jid = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
        else:
            joint = next(j for j in description.joints if j.child == b)
            jid = model.addJoint(joint_ids[joint.parent],
                                 pin.JointModelRevoluteUnaligned(np.asarray(joint.axis, dtype=float)),
                                 pin.SE3(np.asarray(joint.rotation, dtype=float), np.asarray(joint.offset_m, dtype=float)),
                                 joint.name)
        model.appendBodyToJoint(jid, pin.Inertia(link.mass_kg, np.asarray(link.cog_m, dtype=float),
                                                 np.asarray(link.inertia_cog_kg_m2, dtype=float)),
                                pin.SE3.Identity())
        joint_ids.append(jid)
    model.gravity = pin.Motion(np.asarray(gravity_m_s2, dtype=float), np.zeros(3))
    return model, joint_ids


def to_pinocchio_configuration(q) -> np.ndarray:
    """uvms q = [p, (w, x, y, z), θ] → Pinocchio q = [p, (x, y, z, w), θ]."""
    q_pin = np.array(q, dtype=float)
    q_pin[3:6] = q[4:7]
    q_pin[6] = q[3]
    return q_pin
