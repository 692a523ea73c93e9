"""Controllers of the user's that go wrong, for the tests of the loop's boundary checks: one that raises, one
that returns NaN after a while, one that returns an array of the wrong shape. Each wraps the camera PD."""

import numpy as np

from camera_pd import CameraPD  # (the folder of a plug-in's file is on the import path while it loads)


class Raises(CameraPD):
    def compute(self, t, q, zeta, refs):
        if t >= 0.5:
            raise RuntimeError("the thruster driver is not answering")
        return super().compute(t, q, zeta, refs)


class NaNAfter(CameraPD):
    def compute(self, t, q, zeta, refs):
        tau = super().compute(t, q, zeta, refs)
        if t >= 2.0:
            tau[3] = np.nan
        return tau


class WrongShape(CameraPD):
    def compute(self, t, q, zeta, refs):
        return super().compute(t, q, zeta, refs)[:6]
