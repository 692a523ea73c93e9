"""Collision shapes of a vehicle file: the default capsule hull, extra shapes on links, hull overrides, and the
errors that name the shape's field."""

from __future__ import annotations

import numpy as np
import pytest

from uvms import load_vehicle
from uvms.errors import ConfigError
from uvms.model.describe import describe_vehicle
from uvms.model.loader import resolve_vehicle_path
from uvms.model.shapes import Box, Capsule, Sphere, default_hull

PROBE = """
[[shapes]]
name = "probe"
link = "link5"
kind = "sphere"
radius_m = 0.04
position_m = [0.42, 0.0, 0.0]
"""


def vehicle_file(tmp_path, extra: str, hull: str | None = None):
    text = resolve_vehicle_path("aiauv").read_text()
    if hull is not None:
        text = f'hull = "{hull}"\n' + text  # a top-level key: before the file's first table
    path = tmp_path / "vehicle.toml"
    path.write_text(text + extra)
    return path


def test_the_default_hull_is_one_capsule_per_link():
    d = load_vehicle("aiauv").description
    assert [s.name for s in d.shapes] == [link.name for link in d.links]
    assert all(isinstance(s.shape, Capsule) for s in d.shapes)
    for a, b in zip(d.shapes, default_hull(d)):
        assert a.link == b.link and a.shape == b.shape and np.array_equal(a.position_m, b.position_m)


def test_an_extra_shape_and_a_hull_override(tmp_path):
    override = '\n[[shapes]]\nname = "link3"\nlink = "link3"\nkind = "box"\nhalf_extents_m = [0.4, 0.1, 0.1]\n' \
               'position_m = [0.4, 0.0, 0.0]\n'
    d = load_vehicle(vehicle_file(tmp_path, PROBE + override)).description
    names = [s.name for s in d.shapes]
    assert names[-1] == "probe" and len(names) == 10 and names.count("link3") == 1
    probe = d.shapes[-1]
    assert probe.shape == Sphere(0.04) and d.links[probe.link].name == "link5"
    np.testing.assert_array_equal(probe.position_m, [0.42, 0.0, 0.0])
    assert isinstance(next(s for s in d.shapes if s.name == "link3").shape, Box)
    text = describe_vehicle(str(vehicle_file(tmp_path, PROBE)))
    assert any(line.split()[:3] == ["probe", "link5", "sphere"] for line in text.splitlines())


def test_without_a_hull_only_the_given_shapes_remain(tmp_path):
    d = load_vehicle(vehicle_file(tmp_path, PROBE, hull="none")).description
    assert [s.name for s in d.shapes] == ["probe"]


@pytest.mark.parametrize("entry, field", [
    ('name = "p"\nlink = "link5"\nkind = "sphere"\n', "shapes[0].radius_m"),
    ('name = "p"\nlink = "link5"\nkind = "capsule"\nradius_m = 0.05\n', "shapes[0].half_length_m"),
    ('name = "p"\nlink = "link5"\nkind = "sphere"\nradius_m = 0.05\nhalf_extents_m = [1.0, 1.0, 1.0]\n',
     "shapes[0].half_extents_m"),
    ('name = "p"\nlink = "fin"\nkind = "sphere"\nradius_m = 0.05\n', "shapes[0].link"),
    ('name = "p"\nlink = "link5"\nkind = "sphere"\nradius_m = 0.05\nposition_m = [30.0, 0.0, 0.0]\n',
     "shapes[0].position_m"),
    ('name = "p"\nlink = "link5"\nkind = "sphere"\nradius_m = 0.05\nrotation = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], '
     '[0.0, 0.0, -1.0]]\n', "shapes[0].rotation"),
    ('name = "link3"\nlink = "link2"\nkind = "sphere"\nradius_m = 0.05\n', "shapes[0].link"),
    ('name = "p"\nlink = "link5"\nkind = "cone"\nradius_m = 0.05\n', "shapes[0].kind"),
    ('name = "p"\nlink = "link5"\nkind = "sphere"\nradius_m = -0.05\n', "shapes[0].radius_m"),
])
def test_a_bad_shape_names_its_field(tmp_path, entry, field):
    with pytest.raises(ConfigError) as info:
        load_vehicle(vehicle_file(tmp_path, "\n[[shapes]]\n" + entry))
    assert info.value.field == field, str(info.value)


def test_two_shapes_of_one_name_are_refused(tmp_path):
    with pytest.raises(ConfigError) as info:
        load_vehicle(vehicle_file(tmp_path, PROBE + PROBE))
    assert info.value.field == "shapes[1].name"
