"""A baseline's kind is the type of its parameters record (uvms.control.baseline_kernels): the compiled step takes
the step registered under that type, so a kind of its own needs no change to the library's kernels, and a
controller without a baseline takes the compliance step."""

from __future__ import annotations

import numba
import numpy as np
from test_tpik import case

from uvms.control import HierarchicalComplianceController, Level
from uvms.control.baseline_kernels import (
    BASELINES,
    BaselineKind,
    controller_step,
    register_baseline,
)
from uvms.control.compiled import controller_step_kernel, model_terms, step_output_size
from uvms.control.osf import OSFParams
from uvms.control.tpik import TPIKParams
from uvms.records import record

Damper = record("Damper", "gain", """A kind of the test's: τ = −gain · ζ, and zeros in the rest of the step.""")


def _damper_step(model, terms, program, refs, params, q, zeta, out):
    for i in range(out.shape[0]):
        out[i] = 0.0
    for i in range(zeta.shape[0]):
        out[i] = -params.gain * zeta[i]


def _same(params, sets, choice, S):
    return params


register_baseline(Damper, BaselineKind(_damper_step, _same))


@numba.njit
def step(model, program, refs, baseline, q, zeta, out):
    controller_step(model, model_terms(model, q, zeta, True), program, refs, baseline, q, zeta, out)


def test_the_packaged_kinds_are_registered():
    assert {TPIKParams, OSFParams} <= set(BASELINES)


def test_the_step_is_the_one_registered_under_the_baselines_type(aiauv):
    q, zeta, tasks, refs = case(aiauv, np.random.default_rng(0))
    ctl = HierarchicalComplianceController(aiauv, [Level(t, 10.0, 5.0) for t in tasks])
    arrays = ctl.reference_arrays(refs)
    n, r = aiauv.nv, len(tasks)
    compliance, own, direct = (np.zeros(step_output_size(n, r)) for _ in range(3))
    step(aiauv.arrays, ctl.kernel_program, arrays, None, q, zeta, compliance)
    controller_step_kernel(aiauv.arrays, model_terms(aiauv.arrays, q, zeta, True), ctl.kernel_program, arrays, q,
                           zeta, direct)
    np.testing.assert_array_equal(compliance, direct)
    step(aiauv.arrays, ctl.kernel_program, arrays, Damper(2.0), q, zeta, own)
    np.testing.assert_array_equal(own[:n], -2.0 * zeta)
    assert not own[n:].any()
