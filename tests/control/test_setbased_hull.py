"""Several hull set tasks at once, the yielded camera direction, and what a singular mode does (issue 14).

The regular hierarchy [camera; joints] with hull distance tasks (HullDistanceTask) as set tasks. Checked: with two
and with three violated set tasks approaching, all of them enter the top of the hierarchy and the joint task gives
up exactly that many joints (eqs. 26-28 slot by slot, the s_k test), the applied hierarchy keeps strict priority;
a set task whose closest point is on the camera's own link makes the camera yield the direction it needs instead
(no joint moves that point with the camera still); a set task inside its set is never activated by the mode
enumeration; a singular inactive hierarchy raises (with a note, logged) rather than activating a set task, and a
singular active mode is skipped and logged.
"""

from __future__ import annotations

import logging

import numpy as np
import pytest

from helpers import assert_hierarchy_properties
from test_setbased import D_MIN as D_MIN_OBSTACLE
from test_setbased import approaching, configuration, references, regular_levels
from uvms import dynamics as dyn
from uvms.control import CameraTask, JointTask, Level, SphereDistanceTask
from uvms.control.activation import PaperPolicy, RobustPolicy
from uvms.control.setbased import SetBasedController, SetBasedTask
from uvms.control.tasks.base import Task
from uvms.control.tasks.hull import HullDistanceTask
from uvms.errors import SingularityError
from uvms.model.shapes import PlacedShape, Sphere

D_MIN = 0.3  # the hull clearance of the safe sets [m]


def sphere_beside(model, q, body_index, offset, gap, radius=0.2, name="rock"):
    """A sphere ``gap`` from the axis point of link ``body_index`` at ``offset`` along it, in the direction ``up``
    of the world, and ζ moving the whole vehicle towards it."""
    T = dyn.link_poses(model, q)
    shape = next(s for s in model.description.shapes if s.link == body_index)
    R, p = T[body_index, :3, :3], T[body_index, :3, 3]
    point = R @ shape.position_m + p + offset * R @ shape.rotation[:, 0]
    return PlacedShape(name, Sphere(radius), None, np.eye(3), point + np.array([0.0, 0.0, -1.0]) * (
        shape.shape.radius_m + radius + gap))


def hull_set_based(model, bodies, **options):
    tasks = [SetBasedTask(HullDistanceTask.of(model, b), lower=D_MIN, stiffness=200.0, damping=400.0) for b in bodies]
    return SetBasedController(model, regular_levels(), tasks, policy=RobustPolicy(), yielding_task="camera",
                              **options)


def following(model, q, zeta):
    """References under which the camera keeps its present twist (the prior does not brake it)."""
    refs = references()
    refs["camera"] = type(refs["camera"])(velocity=CameraTask().jacobian(model, q) @ zeta, acceleration=np.zeros(6))
    return refs


def moving_up(model, q, speed=0.15, rng=None):
    """ζ with the base rising at ``speed`` (world −z, towards spheres above) and small random rates."""
    rng = rng or np.random.default_rng(1)
    zeta = rng.normal(0.0, 0.01, model.nv)
    zeta[0:3] = dyn.frame_pose(model, q, "base")[:3, :3].T @ np.array([0.0, 0.0, -speed])
    return zeta


@pytest.mark.parametrize("links", [(2, 6), (0, 4, 6)], ids=["two", "three"])
def test_several_hull_tasks_activate_together_and_as_many_joints_drop(aiauv, links):
    q = configuration(aiauv)
    bodies = [sphere_beside(aiauv, q, b, 0.1, 0.2, name=f"rock{b}") for b in links]
    ctl = hull_set_based(aiauv, bodies)
    zeta = moving_up(aiauv, q)
    out = ctl.compute(0.0, q, zeta, references())
    assert set(out.active) == {f"rock{b}" for b in links}, out.active
    assert len(out.excluded_joints) + len(out.yielded) == len(links)
    assert len(set(out.excluded_joints)) == len(out.excluded_joints)
    assert out.control.level_names[:len(links)] == out.active
    joints_level = out.control.level_names.index("joints")
    assert np.diff(out.control.offsets)[joints_level] == 8 - len(out.excluded_joints)
    assert min(out.control.sigma_min) > 1e-4
    assert_hierarchy_properties(aiauv, ctl.controller_for(*ctl.active_mode), q, zeta, out.tau,
                                np.random.default_rng(3))


def test_a_task_on_the_camera_link_makes_the_camera_yield_a_direction(aiauv):
    """The closest point on link5, which carries the camera: with the camera still no joint moves it (every s_k is
    0), so the camera task gives up the one direction the set task needs (a 5-D camera level, all 8 joints kept)
    and the hierarchy stays well conditioned, with strict priority."""
    q = configuration(aiauv)
    body = sphere_beside(aiauv, q, 8, 0.0, 0.2, name="at_the_camera")
    ctl = hull_set_based(aiauv, [body])
    zeta = moving_up(aiauv, q)
    out = ctl.compute(0.0, q, zeta, following(aiauv, q, zeta))
    assert out.active == ("at_the_camera",)
    assert out.yielded == (0,) and out.excluded_joints == ()
    dims = dict(zip(out.control.level_names, np.diff(out.control.offsets)))
    assert dims == {"at_the_camera": 1, "camera": 5, "joints": 8}
    assert min(out.control.sigma_min) > 1e-3
    assert_hierarchy_properties(aiauv, ctl.controller_for(*ctl.active_mode), q, zeta, out.tau,
                                np.random.default_rng(4))
    # the yielded direction is kept while the task needs about the same one (eq. 28's kin)
    first = ctl.active_mode[1][0]
    q_moved = q.copy()
    q_moved[7:] += 0.01
    again = ctl.compute(0.01, q_moved, zeta, following(aiauv, q_moved, zeta))
    assert again.yielded == (0,) and ctl.active_mode[1][0] == pytest.approx(first)
    without = SetBasedController(aiauv, regular_levels(), ctl.set_tasks, policy=RobustPolicy())
    with pytest.raises(SingularityError):  # no yielding task: every joint is singular (what the paper would do)
        without.compute(0.0, q, zeta, following(aiauv, q, zeta))


def test_a_task_inside_its_set_is_never_activated(aiauv):
    """Two set tasks, one violated, the other far inside its set: only the violated one enters, whatever the far
    one's prior (modes with a task inside its set are not tried)."""
    q = configuration(aiauv)
    near = sphere_beside(aiauv, q, 4, 0.1, 0.2, name="near")
    far = sphere_beside(aiauv, q, 2, 0.1, 1.5, name="far")
    ctl = hull_set_based(aiauv, [far, near])
    out = ctl.compute(0.0, q, moving_up(aiauv, q), references())
    assert out.active == ("near",)


class Rank5Camera(CameraTask):
    """The camera task with its last row a copy of the first: a singular 6-D level whatever the state."""

    def jacobian(self, model, q):
        J = super().jacobian(model, q).copy()
        J[5] = J[0]
        return J

    def compiled(self, model):
        return None


def test_a_singular_inactive_hierarchy_raises_instead_of_activating(aiauv, caplog):
    """Algorithm 1's prior is the inactive hierarchy's torque: when that hierarchy is singular the set task is not
    activated for it (as it was before: the mode loop went on to the next mode); the error says so, and it is
    logged."""
    q = configuration(aiauv)
    body = sphere_beside(aiauv, q, 4, 0.1, 0.2)
    task = SetBasedTask(HullDistanceTask.of(aiauv, body), lower=D_MIN)
    ctl = SetBasedController(aiauv, [Level(Rank5Camera(), 0.0, 300.0), Level(JointTask(), 20.0, 15.0)], [task],
                             policy=RobustPolicy())
    with caplog.at_level(logging.ERROR, logger="uvms.control.setbased"):
        with pytest.raises(SingularityError, match="inactive mode"):
            ctl.compute(0.0, q, moving_up(aiauv, q), references())
    assert any("inactive hierarchy is singular" in r.message for r in caplog.records)
    assert ctl.active_mode[0] == ()


def test_a_singular_active_mode_is_skipped_and_logged(aiauv, caplog):
    """Two set tasks on or beyond their bounds: a joint-limit task on joint 3, moving back inside, and an obstacle
    approached. With an s_k tolerance that no joint passes, the chooser gives up the joint nearest its reference
    whatever it is (joint 6 here): the mode of the limit task alone is then singular (joint 3 in two levels),
    skipped with a warning, and the obstacle's mode is applied."""
    q = configuration(aiauv)
    theta_C = q[7:] - 0.3
    theta_C[6] = q[7 + 6] - 0.01  # joint 6 nearest its reference
    refs = references(theta_C)
    limit = SetBasedTask(JointTask(name="limit", joints=(3,)), lower=float(q[7 + 3]) + 0.01)
    center, zeta = approaching(aiauv, q, (0.3, -0.5, 0.2))
    zeta[6 + 3] = 0.05  # θ̇_3 > 0: the limit task may stay inactive, heading back into its set
    obstacle = SetBasedTask(SphereDistanceTask(name="obstacle", center_m=tuple(center)), lower=D_MIN_OBSTACLE)
    ctl = SetBasedController(aiauv, regular_levels(), [limit, obstacle], policy=PaperPolicy(), swap_tolerance=1e9)
    with caplog.at_level(logging.WARNING, logger="uvms.control.setbased"):
        out = ctl.compute(0.0, q, zeta, refs)
    assert out.skipped_modes == 1
    assert any("skipped" in r.message for r in caplog.records)
    assert out.active == ("obstacle",) and out.excluded_joints == (6,)


def test_reduced_task_references_and_gains(aiauv):
    """The yielded camera level's references are P ν^d, P ν̇^d and its damping P D Pᵀ (a 5 × 5 block)."""
    q = configuration(aiauv)
    body = sphere_beside(aiauv, q, 8, 0.0, 0.2, name="at_the_camera")
    ctl = hull_set_based(aiauv, [body])
    zeta = moving_up(aiauv, q)
    refs = following(aiauv, q, zeta)
    ctl.compute(0.0, q, zeta, refs)
    assert ctl.active_mode[0] == (0,)
    mode_ctl = ctl.controller_for(*ctl.active_mode)
    level = mode_ctl.levels[1]
    P = level.task.selection
    assert P.shape == (5, 6) and np.allclose(P @ P.T, np.eye(5))
    reduced = ctl._references(*ctl.active_mode, [0.0], refs)["camera"]
    np.testing.assert_allclose(reduced.velocity, P @ refs["camera"].velocity)
    np.testing.assert_allclose(level.damping, P @ (300.0 * np.eye(6)) @ P.T)
    direction = np.asarray(ctl.active_mode[1][0])
    np.testing.assert_allclose(P @ direction, np.zeros(5), atol=1e-12)
    assert isinstance(level.task, Task)
