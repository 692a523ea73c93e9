"""A sensor of your own: the base's depth as a pressure sensor reads it (white noise of ``noise_m``), and a
constant camera velocity offset it asks the mission to add to the camera task's reference (``drift_m_s``).

In a scenario file:

    [[sensors]]
    name = "depth"
    plugin = "examples/plugins/depth_sensor.py:DepthSensor"
    options = { noise_m = 0.01, seed = 3 }
    route = { task = "camera", velocity = "drift" }   # optional
"""

import numpy as np


class DepthSensor:
    def __init__(self, model, options):
        self.noise_m, self.seed = float(options.get("noise_m", 0.0)), int(options.get("seed", 0))
        self.drift = np.array(options.get("drift_m_s", [0.0] * 3) + [0.0] * 3)  # camera frame [m/s, rad/s]
        self.reset()

    def reset(self):
        self.rng = np.random.default_rng(self.seed)

    def measure(self, t, q, zeta):
        return {"depth_m": q[2] + self.noise_m * self.rng.standard_normal(), "drift": self.drift}
