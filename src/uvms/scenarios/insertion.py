"""Docking into the station: a probe on the vehicle's head, a funnel on the station's face, and an insertion phase
of the docking scenario under the compliance of the camera task (docs/geometry.md §4).

**Geometry.** The probe is a capsule of ``probe.length_m`` and ``probe.radius_m`` on the camera's link, along
the camera's optical axis (z), from the camera forwards. The receptacle is a funnel (a cone body) about the
connector: its seat circle on the station's face, its mouth ``receptacle.depth_m`` out along the face's normal;
the face itself (the station box) is the seat plate.

**Phases.** *Approach*: today's docking (IBVS to the standoff, velocity-mode camera task). Once the docking
criteria hold for ``simulation.settle_time_s`` the *insertion* starts:

* the camera is no longer used: near the station the markers leave its view, so the pose reference is the camera
  pose at that moment (the pose IBVS converged to, as the vehicle's navigation holds it), not the image;
* the camera task switches to pose mode with the stiffness K_c (``insertion.axial_stiffness_N_m`` along the
  station axis, the lateral and angular stiffnesses across it) and the damping D_c: the task's closed loop is then
  Λ ẍ̃ + (μ + D_c) ẋ̃ + K_c x̃ = F_contact (eq. 17), a compliance with no force measurement;
* the reference moves along the station axis at ``insertion.speed_m_s`` until it is ``insertion.preload_m`` past
  the seat (a :class:`~uvms.sim.mission.PoseRamp`): seated, the probe pushes with K_c δ;
* with the disturbance observer on, its compensation freezes at the insertion's start: it keeps cancelling the
  current's drag estimated during the approach, and the contact force meets the compliance instead of being
  compensated away (``Mission.freeze_compensation``).

The probe is *latched* when its tip is within the radial and axial tolerances of the seat and the seat's contact
force is within ``force_tolerance`` of K_axial δ, for ``hold_time_s``: the run ends there. A run that does not
latch says why: *lost* (the markers left the image before IBVS converged), *jammed* (no axial progress for
``jam_time_s`` while not seated), *excessive force* (above ``max_force_N``), or the duration ran out.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import model_validator

from uvms.configfile import Finite, InvalidValue, NonNegative, Positive, Section, numbers
from uvms.control import CameraTask, JointTask, Level
from uvms.control.setbased import SetBasedController
from uvms.dynamics import frame_pose
from uvms.model.shapes import Capsule, Cone, PlacedShape
from uvms.sim.control import BuiltinController
from uvms.sim.mission import Mission, PoseRamp

CameraGains = numbers(6, NonNegative, as_list=True)


class ProbeSection(Section):
    length_m: Positive = 0.3  # from the camera along its optical axis to the tip
    radius_m: Positive = 0.03


class ReceptacleSection(Section):
    seat_radius_m: Positive = 0.04  # the funnel at the face
    mouth_radius_m: Positive = 0.15  # its open end
    depth_m: Positive = 0.12  # how far it stands out of the face
    wall_thickness_m: NonNegative = 0.01

    @model_validator(mode="after")
    def _opens(self):
        if self.mouth_radius_m <= self.seat_radius_m:
            raise InvalidValue(f"{self.mouth_radius_m:g} m does not exceed receptacle.seat_radius_m = "
                               f"{self.seat_radius_m:g} m", "a mouth wider than the seat", field="mouth_radius_m")
        return self


class InsertionSection(Section):
    enabled: bool = False
    speed_m_s: Positive = 0.03  # of the reference along the station axis
    preload_m: NonNegative = 0.02  # δ: how far the reference ends past the seat
    axial_stiffness_N_m: Positive = 1000.0  # K_c along the station axis
    lateral_stiffness_N_m: NonNegative = 100.0  # K_c across it (soft: the funnel guides the probe in)
    angular_stiffness_Nm_rad: NonNegative = 50.0
    damping: CameraGains = [400.0, 400.0, 400.0, 60.0, 60.0, 60.0]  # D_c [N s/m ×3, N m s/rad ×3], camera frame
    radial_tolerance_m: Positive = 0.025  # the tip's distance from the axis when seated (the latch's play)
    axial_tolerance_m: Positive = 0.005  # the tip's distance from the seat when seated
    force_tolerance: Positive = 0.2  # the seat force within this fraction of K_axial δ
    hold_time_s: Positive = 1.0
    jam_time_s: Positive = 3.0
    max_force_N: Positive = 150.0
    lateral_offset_m: Finite = 0.0  # a misaligned final approach: the reference shifted along the face's y axis


def probe_shape(plant, probe: ProbeSection) -> PlacedShape:
    """The probe: a capsule on the camera's link, from the camera forwards along its optical axis."""
    mount = plant.description.camera
    axis = mount.rotation[:, 2]  # the camera's z in the link frame
    half = 0.5 * probe.length_m - probe.radius_m
    if half < 0.0:
        raise InvalidValue(f"{probe.length_m:g} m is shorter than the probe's diameter",
                           f"at least {2 * probe.radius_m:g} m", field="probe.length_m")
    centre = mount.position_m + 0.5 * probe.length_m * axis
    x = axis / np.linalg.norm(axis)  # the capsule's axis is its x
    helper = np.array([0.0, 0.0, 1.0]) if abs(x[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    y = np.cross(helper, x)
    y /= np.linalg.norm(y)
    return PlacedShape("probe", Capsule(probe.radius_m, half), mount.link, np.column_stack([x, y, np.cross(x, y)]),
                       centre)


def funnel_pose(station) -> np.ndarray:
    """T_world_funnel: at the connector on the face, x along the face's outward normal."""
    T = np.eye(4)
    T[:3, :3] = station.rotation
    T[:3, 3] = station.position_m
    return T


def receptacle_body(station, receptacle: ReceptacleSection) -> PlacedShape:
    T = funnel_pose(station)
    return PlacedShape("receptacle", Cone(receptacle.seat_radius_m, receptacle.mouth_radius_m, receptacle.depth_m,
                                          receptacle.wall_thickness_m), None, T[:3, :3], T[:3, 3])


def insertion_stiffness(ins: InsertionSection) -> np.ndarray:
    """K_c in the camera frame (x, y across the axis, z along it; then the rotations)."""
    lat, ang = ins.lateral_stiffness_N_m, ins.angular_stiffness_Nm_rad
    return np.array([lat, lat, ins.axial_stiffness_N_m, ang, ang, ang])


class InsertionMission(Mission):
    """The approach of the docking scenario, then the insertion (module docstring). ``scenario`` is the docking
    scenario that built it (its plant, controller settings, station, probe)."""

    state_fields = ("phase", "insertion_start_s", "latched_at_s")

    def __init__(self, scenario, approach: Mission):
        self.scenario = scenario
        self.phase = "approach"
        self.insertion_start_s = math.nan
        self.latched_at_s = math.nan
        super().__init__(references=dict(approach.references), criteria=dict(approach.criteria),
                         settle_periods=approach.settle_periods, watch_events=True,
                         event_reason=approach.event_reason, targets=approach.targets, probe=approach.probe)

    def on_event(self, t: float, sim=None) -> bool:
        if self.phase == "insertion":
            self.latched_at_s = t
            return True
        s, ins = self.scenario, self.scenario.config.insertion
        T_c = frame_pose(s.plant, sim.state.q, "camera")  # the converged pose: the reference from here on
        T_c[:3, 3] += ins.lateral_offset_m * s.station.rotation[:, 1]
        normal = s.station.rotation[:, 0]
        tip = T_c[:3, 3] + s.config.probe.length_m * T_c[:3, 2]
        to_seat = float(normal @ (tip - s.station.position_m))
        self.ramp = PoseRamp("camera", T_c, -normal, ins.speed_m_s, t, max(0.0, to_seat) + ins.preload_m)
        self.phase, self.insertion_start_s = "insertion", t
        target = ins.axial_stiffness_N_m * ins.preload_m
        self.criteria = {"probe_axial_m": ins.axial_tolerance_m, "probe_radial_m": ins.radial_tolerance_m,
                         "latch_force_error_N": ins.force_tolerance * target}
        self.settle_periods = int(round(ins.hold_time_s / s.config.control_period_s))
        self.event_reason = f"latched: seated and pushing {target:g} N ± {100 * ins.force_tolerance:g} % for " \
                            f"{ins.hold_time_s:g} s"
        if isinstance(sim.controller, BuiltinController):  # (a controller of the user's takes the ramp's pose)
            sim.controller.use(insertion_controller(s))
        sim.state.camera.active[0] = 0.0  # near the station the markers leave the view: the camera is off
        self.freeze_compensation = True  # an observer's compensation holds the current's drag, not the contact
        return False


def insertion_controller(scenario) -> SetBasedController:
    """The docking scenario's hierarchy with the camera task in pose mode (K_c, D_c of ``[insertion]``), in the
    scenario's ``controller.kind`` (a baseline maps these gains as the approach's)."""
    cfg = scenario.config
    ins = cfg.insertion
    levels = [Level(CameraTask(), insertion_stiffness(ins), np.array(ins.damping)),
              Level(JointTask(n_joints=scenario.plant.n_joints), cfg.controller.joint_stiffness,
                    cfg.controller.joint_damping)]
    return scenario.build_controller(levels)


def latch_summary(scenario, run, mission: InsertionMission) -> dict:
    """``latched``, ``latch_time_s``, ``peak_contact_force_N`` (station and receptacle), ``preload_force_N``
    (the seat's mean force over the hold) and, without a latch, why (``insertion_failure``)."""
    ins, traj = scenario.config.insertion, run.trajectory
    _, bodies = run.contact_summary()
    peak = max(bodies[name]["max_contact_force_N"] for name in ("station", "receptacle"))
    latched = run.event and not math.isnan(mission.latched_at_s)
    out = {"insertion_start_s": mission.insertion_start_s, "latched": bool(latched),
           "latch_time_s": mission.latched_at_s if latched else math.nan, "peak_contact_force_N": peak,
           "preload_force_N": math.nan, "insertion_failure": ""}
    t = traj["t_s"]
    if latched:
        hold = t >= mission.latched_at_s - ins.hold_time_s
        out["preload_force_N"] = float(np.mean(traj["station_contact_force_N"][hold]))
        return out
    if math.isnan(mission.insertion_start_s):
        out["insertion_failure"] = ("lost: " + run.reason) if "VisibilityError" in run.reason else \
            "the approach did not converge"
    elif peak > ins.max_force_N:
        out["insertion_failure"] = f"excessive force: {peak:.1f} N > insertion.max_force_N = {ins.max_force_N:g} N"
    else:
        axial, radial = traj["probe_axial_m"], traj["probe_radial_m"]
        window = int(round(ins.jam_time_s / scenario.config.control_period_s))
        inserting = np.flatnonzero(t >= mission.insertion_start_s)
        last = inserting[-1]
        mouth = scenario.config.receptacle.mouth_radius_m
        jammed = len(inserting) > window and axial[last] > ins.axial_tolerance_m and \
            axial[inserting[-1 - window]] - axial[last] < 1e-3
        if radial[last] > mouth:
            out["insertion_failure"] = (f"missed the receptacle: the tip {radial[last]:.3f} m from its axis "
                                        f"(mouth radius {mouth:g} m)")
        elif jammed:
            out["insertion_failure"] = (f"jammed: the tip {axial[last]:.3f} m from the seat, no progress in "
                                        f"{ins.jam_time_s:g} s")
        else:
            out["insertion_failure"] = "not latched within the duration"
    return out


