"""Compliant contact (uvms.geometry.contact) on the plant: static equilibria, energy, restitution, friction, and
the contact force against its definition.

The vehicle of most tests is one capsule (a single-link vehicle file, 1 m long, radius 0.1 m, 32 kg, added mass
and all), so that its motions against a plane are the textbook ones; the wall test pushes it with a constant
surge force. Each test integrates the plant alone (no controller) through :meth:`uvms.sim.plant.Plant.period`, the
path the engine takes."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from uvms import dynamics
from uvms.geometry.contact import (
    CLEARANCE,
    FORCE,
    NORMAL_SUM,
    POINTS,
    PRESSURE,
    STATS_WIDTH,
    ContactModel,
    Material,
    contact_pass,
    contact_workspace,
    restitution,
)
from uvms.model.loader import load_description
from uvms.model.shapes import PlacedShape, Plane, Sphere, seabed
from uvms.model.vehicle import VehicleModel, load_vehicle
from uvms.scenarios.environment import frame_with_z
from uvms.sim.plant import Plant

RADIUS, LENGTH = 0.1, 1.0
CAPSULE = f"""\
name = "capsule"
[[links]]
name = "body"
length_m = {LENGTH}
radius_m = {RADIUS}
"""
PERIOD = 0.01


@pytest.fixture(scope="module")
def capsule_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("vehicle") / "capsule.toml"
    path.write_text(CAPSULE)
    return path


def capsule_model(path, *, buoyancy=True, **options) -> VehicleModel:
    """The one-capsule vehicle; ``buoyancy=False`` keeps its weight and drops its buoyancy."""
    description = load_description(path)
    if not buoyancy:
        description = replace(description, links=tuple(replace(link, displaced_volume_m3=0.0)
                                                       for link in description.links))
    return VehicleModel(description, **options)


def plant_with(model, bodies, material, substeps=1, contact_dt_s=0.001) -> Plant:
    contact = ContactModel.of(model, bodies, [material] * len(bodies), dt_s=contact_dt_s)
    return Plant(model, PERIOD / substeps, substeps, contact=contact)


def run_plant(plant, q, zeta, seconds, tau=None, each=None):
    tau = np.zeros(plant.model.nv) if tau is None else np.asarray(tau, dtype=float)
    plant.state = plant.new_state()  # (kept on the plant: the tests read its contact state after the run)
    for k in range(round(seconds / PERIOD)):
        q, zeta = plant.period(q, zeta, tau, k * PERIOD, plant.state)
        if each is not None:
            each(q, zeta)
    return q, zeta, plant.state.acc


def level_pose(model, z_m):
    q = model.neutral_configuration()
    q[2] = z_m
    return q


def total_force(plant, q, zeta):
    """The total contact force on the vehicle at (q, ζ) (world), from the exact contact state."""
    plant.state = plant.new_state()
    plant.period(q, zeta, np.zeros(plant.model.nv), 0.0, plant.state)  # stats: the state at the period's start
    return plant.state.stats[:, FORCE:FORCE + 3].sum(axis=0)


def test_a_capsule_resting_on_a_plane_carries_its_weight(capsule_file):
    """Buoyancy off: at rest on the seabed the contact force equals the weight, m g, upwards (two end spheres
    carry it)."""
    model = capsule_model(capsule_file, buoyancy=False)
    weight = model.total_mass_kg() * model.description.gravity_m_s2
    plant = plant_with(model, [seabed(1.0)], Material(stiffness_N_m=5e4, dissipation_s_m=5.0))
    q, zeta, acc = run_plant(plant, level_pose(model, 1.0 - RADIUS - 0.01), np.zeros(model.nv), 6.0)
    assert np.linalg.norm(zeta) < 1e-4
    F = total_force(plant, q, zeta)
    assert F[2] == pytest.approx(-weight, rel=1e-4)
    assert np.hypot(F[0], F[1]) < 1e-6 * weight
    assert plant.state.stats[0, POINTS] == 2
    depth = -plant.state.stats[0, CLEARANCE]
    assert depth == pytest.approx(weight / 2 / 5e4, rel=1e-3)  # each end: k δ = m g / 2
    assert acc[0, 2] > 5.0  # in contact for (almost) all of the run
    # the two ends carry equal loads, so the centre of pressure is under the capsule's middle (its centre of
    # mass: no moment about it), on the seabed within the penetration
    stats = plant.state.stats[0]
    assert stats[NORMAL_SUM] == pytest.approx(weight, rel=1e-4)
    centre = stats[PRESSURE:PRESSURE + 3] / stats[NORMAL_SUM]
    np.testing.assert_allclose(centre[:2], [q[0] + LENGTH / 2, q[1]], atol=1e-6)
    assert abs(centre[2] - 1.0) <= depth + 1e-9


def test_a_neutral_vehicle_pushed_against_a_wall_by_a_constant_thrust(capsule_file):
    """A constant surge force of 40 N on the neutrally buoyant capsule against a wall ahead of its nose: at
    steady state the wall pushes back with 40 N."""
    model = capsule_model(capsule_file)
    wall = PlacedShape("wall", Plane(), None, frame_with_z((-1.0, 0.0, 0.0)), (LENGTH + 0.05, 0.0, 0.0))
    plant = plant_with(model, [wall], Material(stiffness_N_m=5e4, dissipation_s_m=5.0))
    tau = np.zeros(model.nv)
    tau[0] = 40.0
    q, zeta, _ = run_plant(plant, level_pose(model, 0.0), np.zeros(model.nv), 12.0, tau)
    assert np.linalg.norm(zeta) < 1e-4
    F = total_force(plant, q, zeta)
    np.testing.assert_allclose(F, [-40.0, 0.0, 0.0], atol=1e-3)


def drop(capsule_file, material, speed_m_s=0.4, seconds=0.6, contact_dt_s=0.001, **options):
    """The level capsule, gravity and damping off, moving down at ``speed_m_s`` onto a plane 2 cm below it: the
    kinetic + contact-potential energy at every period, and the heave rate."""
    model = capsule_model(capsule_file, damping=False, restoring=False, **options)
    plant = plant_with(model, [seabed(1.0)], material, contact_dt_s=contact_dt_s)
    q = level_pose(model, 1.0 - RADIUS - 0.02)
    zeta = np.zeros(model.nv)
    zeta[2] = speed_m_s
    k, n = material.stiffness_N_m, material.exponent
    energy, heave = [], []

    def record(q, zeta):
        depth = max(0.0, q[2] + RADIUS - 1.0)  # both ends alike: the capsule stays level
        energy.append(dynamics.kinetic_energy(model, q, zeta) + 2.0 * k * depth ** (n + 1) / (n + 1))
        heave.append(zeta[2])

    record(q, zeta)
    run_plant(plant, q, zeta, seconds, each=record)
    return np.array(energy), np.array(heave)


@pytest.mark.parametrize("exponent", [1.0, 1.5])
def test_elastic_contact_conserves_energy_over_a_bounce(capsule_file, exponent):
    """No damping, no friction, no dissipation: kinetic + contact potential is conserved through the bounce, to
    RK4's accuracy: 2e-4 of it at the default 1 ms contact substep (k = 1e5 N/m, ω h = 0.06). For the linear law
    the error falls about 4-fold with a step half as long (second order: it is made where the force's slope
    jumps, at touch and release); for Hertz's it depends on where the touch falls between substeps. The capsule
    leaves at the speed it came."""
    material = Material(stiffness_N_m=1e5 if exponent == 1.0 else 3e6, dissipation_s_m=0.0, friction=0.0,
                        exponent=exponent)
    energy, heave = drop(capsule_file, material)
    assert heave[-1] == pytest.approx(-heave[0], rel=2e-4)  # it bounced, and left at the speed it came
    error = np.max(np.abs(energy - energy[0])) / energy[0]
    assert error < 2e-4
    if exponent == 1.0:
        finer, _ = drop(capsule_file, material, contact_dt_s=0.0005)
        assert np.max(np.abs(finer - finer[0])) / finer[0] < error / 3


def test_hunt_crossley_damping_never_adds_energy(capsule_file):
    energy, heave = drop(capsule_file, Material(stiffness_N_m=1e5, dissipation_s_m=2.0, friction=0.0))
    assert heave[-1] < 0.0  # it bounced
    assert np.all(np.diff(energy) <= 1e-9 * energy[0])
    assert energy[-1] < 0.9 * energy[0]


@pytest.mark.parametrize("dissipation, speed", [(0.5, 0.4), (2.0, 0.3), (4.0, 0.2)])
def test_restitution_matches_the_hunt_crossley_closed_form(capsule_file, dissipation, speed):
    """The rebound speed over the impact speed solves G(−e v₀) = G(v₀) whatever the mass and stiffness."""
    material = Material(stiffness_N_m=1e5, dissipation_s_m=dissipation, friction=0.0)
    _, heave = drop(capsule_file, material, speed_m_s=speed)
    e = -heave[-1] / heave[0]
    assert e == pytest.approx(restitution(dissipation, speed), rel=2e-3)
    assert e < 1.0


def test_the_closed_form_of_restitution():
    assert restitution(0.0, 1.0) == 1.0
    for d, v in ((0.1, 0.1), (1.0, 0.3), (3.0, 0.5)):
        e = restitution(d, v)
        x = d * v
        assert -e * x - math.log1p(-e * x) == pytest.approx(x - math.log1p(x), rel=1e-12)
        assert 0.0 < e < 1.0
    assert restitution(0.01, 0.1) == pytest.approx(1.0 - 2.0 / 3.0 * 0.001, abs=1e-6)


def incline(capsule_file, slope_deg, friction, seconds=3.0):
    """The capsule (weight only, damping off) lying along the fall line of a plane tilted by ``slope_deg``: its
    speed along the slope at every period."""
    model = capsule_model(capsule_file, buoyancy=False, damping=False)
    phi = math.radians(slope_deg)
    normal = (math.sin(phi), 0.0, -math.cos(phi))  # NED: up, tilted so that the slope falls towards +x
    plane = PlacedShape("slope", Plane(), None, frame_with_z(normal), (0.0, 0.0, 1.0))
    plant = plant_with(model, [plane], Material(stiffness_N_m=5e4, dissipation_s_m=5.0, friction=friction))
    q = model.neutral_configuration()
    q[3:7] = (math.cos(-phi / 2), 0.0, math.sin(-phi / 2), 0.0)  # pitched down the slope (about y by φ)
    n = np.array(normal)
    centre = np.array([0.0, 0.0, 1.0]) + (RADIUS - 0.002) * n
    q[0:3] = centre  # the axis at the link origin, both ends on the plane
    speeds = []
    run_plant(plant, q, np.zeros(model.nv), seconds, each=lambda q, zeta: speeds.append(abs(zeta[0])))
    return np.array(speeds)


def test_friction_holds_below_its_angle_and_gives_way_above(capsule_file):
    """μ = 0.5: at tan φ = 0.3 the capsule creeps at the regularized stiction's speed v_s tan φ / μ (< v_s, not
    accelerating); at tan φ = 0.7 it slides away, accelerating."""
    v_s = Material().stiction_speed_m_s
    held = incline(capsule_file, math.degrees(math.atan(0.3)), 0.5)
    assert held[-1] < v_s
    assert held[-1] == pytest.approx(v_s * 0.3 / 0.5, rel=0.05)
    assert abs(held[-1] - held[-50]) < 1e-3 * v_s
    slides = incline(capsule_file, math.degrees(math.atan(0.7)), 0.5)
    assert slides[-1] > 100 * v_s
    assert slides[-1] > slides[-50] + 0.1


def test_the_contact_force_is_the_hunt_crossley_force_at_the_witness(capsule_file):
    """A sphere body pressed into the capsule's side, the capsule moving: the generalized force is
    J_pᵀ(F_n n + F_t) at the contact point, with F_n and F_t from the material's law."""
    model = capsule_model(capsule_file)
    material = Material(stiffness_N_m=2e4, dissipation_s_m=1.5, friction=0.4, stiction_speed_m_s=0.05)
    ball = PlacedShape("ball", Sphere(0.2), None, np.eye(3), (0.4, 0.0, 0.29))  # 1 cm into the underside
    contact = ContactModel.of(model, [ball], [material])

    body, _, ints, _ = model.arrays
    q = level_pose(model, 0.0)
    zeta = np.zeros(model.nv)
    zeta[0], zeta[2], zeta[4] = 0.03, 0.02, 0.1  # surge, heave, pitch rate
    tau = np.zeros(model.nv)
    stats = np.empty((1, STATS_WIDTH))
    contact_pass(body, ints, contact.vehicle_rows, contact.body_rows, contact.material_rows, True, q, zeta, True,
                 contact_workspace(model.n_bodies, model.nv), tau, stats)
    depth = 0.01
    n = np.array([0.0, 0.0, -1.0])  # from the ball towards the capsule
    point = np.array([0.4, 0.0, 0.09 + 0.5 * depth])  # midway between the surfaces (0.1 and 0.09 below the axis)
    v = zeta[0:3] + np.cross(zeta[3:6], point)  # level at the origin: the base frame is the world's
    vn = v @ n
    fn = material.stiffness_N_m * depth * (1.0 - material.dissipation_s_m * vn)
    vt = v - vn * n
    F = fn * n - material.friction * fn * vt / max(np.linalg.norm(vt), material.stiction_speed_m_s)
    np.testing.assert_allclose(tau, np.concatenate([F, np.cross(point, F)]), rtol=1e-12, atol=1e-12)
    assert stats[0, CLEARANCE] == pytest.approx(-depth, abs=1e-12)
    np.testing.assert_allclose(stats[0, FORCE:FORCE + 3], F, rtol=1e-12)


def test_with_contact_off_the_distances_stay_and_nothing_pushes(capsule_file):
    model = capsule_model(capsule_file, buoyancy=False)
    contact = ContactModel.of(model, [seabed(1.0)], [Material()], enabled=False)
    plant = Plant(model, PERIOD, 1, contact=contact)
    q, zeta, acc = run_plant(plant, level_pose(model, 1.0 - RADIUS - 0.01), np.zeros(model.nv), 1.0)
    assert q[2] > 1.0 - RADIUS + 0.05  # fell through
    assert acc[0, 0] < -0.05 and acc[0, 1] == 0.0 and acc[0, 2] == 0.0  # penetrated, no force, no contact time


def test_the_aiauv_hull_rests_on_the_seabed():
    """The whole vehicle (9 capsules, 8 free joints), heavier than water by 5 %, settles on the seabed: the
    contact carries its net weight."""
    model = load_vehicle("aiauv")
    links = tuple(replace(link, displaced_volume_m3=link.displaced_volume_m3 / 1.05)
                  for link in model.description.links)
    model = VehicleModel(replace(model.description, links=links))
    net = sum(link.mass_kg - model.description.fluid_density_kg_m3 * link.displaced_volume_m3
              for link in links) * model.description.gravity_m_s2
    plant = plant_with(model, [seabed(1.0)], Material(stiffness_N_m=5e4, dissipation_s_m=5.0))
    q, zeta, _ = run_plant(plant, level_pose(model, 1.0 - 0.09 - 0.005), np.zeros(model.nv), 8.0)
    F = total_force(plant, q, zeta)
    assert F[2] == pytest.approx(-net, rel=2e-3)
    assert plant.state.stats[0, POINTS] >= 9


@pytest.mark.parametrize("scenario", ["docking", "intervention"])
def test_the_exact_clearance_is_the_smallest_distance_over_every_pair(scenario):
    """The contact state's clearance of each environment body (its pairs examined in the order of their lower
    bounds, the rest skipped) equals the smallest exact distance over all of the vehicle's shapes, computed pair by
    pair (uvms.geometry.DistanceQuery), apart and penetrating, for vehicles of capsules (the AIAUV: a sphere, a
    box and the seabed) and of boxes and capsules (the BlueROV2 with its arm: the handle and its panel)."""
    from uvms.geometry.api import DistanceQuery
    from uvms.sim.engine import Simulation

    sim = Simulation.from_scenario(scenario)
    contact, model = sim.plant.contact, sim.plant.model
    body, _, ints, _ = model.arrays
    query = DistanceQuery(model, contact.vehicle_shapes, contact.bodies)
    rng = np.random.default_rng(7)
    stats = np.empty((len(contact.bodies), STATS_WIDTH))
    ws = contact_workspace(model.n_bodies, model.nv)
    zeta = np.zeros(model.nv)
    touching = 0
    for k in range(40):
        q = sim.q0.copy()
        target = contact.bodies[k % len(contact.bodies)].position_m
        reach = rng.uniform(0.3, 1.1)  # from part of the way to past the body's centre
        q[:3] = q[:3] + reach * (np.asarray(target) - q[:3]) + rng.normal(0.0, 0.15, 3)
        q[7:] = q[7:] + rng.normal(0.0, 0.4, model.nv - 6)
        contact_pass(body, ints, contact.vehicle_rows, contact.body_rows, contact.material_rows, False, q, zeta,
                     True, ws, np.zeros(model.nv), stats)
        smallest = query(q).distance_m.min(axis=0)
        np.testing.assert_allclose(stats[:, CLEARANCE], smallest, rtol=0, atol=1e-12)
        touching += int((smallest < 0.0).any())
    assert 0 < touching < 40  # both cases were met
