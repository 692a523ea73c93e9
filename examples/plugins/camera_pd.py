"""A controller of your own: a PD on the camera pose, gravity and buoyancy compensated, the joints held.

    τ = J_cᵀ(−K_p x̃_c − K_d ν_c) + g(q) − K_θ(θ − θ_C) − D_θ θ̇

Run it on any scenario, e.g. ``uvms run station-keeping --set controller.plugin='"examples/plugins/camera_pd.py:CameraPD"'``
(or from Python: ``uvms.Simulation.from_scenario("station-keeping", controller=CameraPD(model, {}))``).
"""

import numpy as np

from uvms import dynamics
from uvms.control import CameraTask


class CameraPD:
    def __init__(self, model, options):
        self.model, self.camera = model, CameraTask()
        self.kp = np.array(options.get("kp", [2000.0] * 3 + [1000.0] * 3))  # [N/m, N m/rad]
        self.kd = np.array(options.get("kd", [400.0] * 3 + [150.0] * 3))  # [N s/m, N m s/rad]
        self.k_theta, self.d_theta = options.get("k_theta", 20.0), options.get("d_theta", 15.0)

    def reset(self):
        """(No state of its own.)"""

    def compute(self, t, q, zeta, refs):
        J = dynamics.frame_jacobian(self.model, q, "camera")
        wrench = -self.kp * self.camera.error(self.model, q, refs["camera"]) - self.kd * (J @ zeta)
        tau = J.T @ wrench + dynamics.restoring_forces(self.model, q)
        tau[6:] -= self.k_theta * (q[7:] - refs["joints"].position) + self.d_theta * zeta[6:]
        return tau
