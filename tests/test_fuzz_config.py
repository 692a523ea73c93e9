"""Bad input never ends in a traceback (issue #12, "nothing lost, nothing mixed"): every field of the scenario
schema and of the vehicle schema, fuzzed.

Each case changes one field of a valid scenario (the packaged one) or a valid vehicle file (the built-in AIAUV
with every optional value written out) to NaN, ±inf, a negative, zero or huge number, a value of the wrong
type, an empty vector or one of the wrong length. The case must end either

* in a :class:`~uvms.errors.ConfigError` whose one-line message names the changed field (with the index of a
  bad entry: ``obstacle.center_m[1]``), or
* in a valid configuration, every number of which is finite (unless the field documents ``inf``). A valid
  scenario is then built and run for 0.1 s: the build may still raise a ConfigError naming the field (a check
  that needs the vehicle), and the run ends with ``ok`` or ``failed`` and a reason, never with an exception.
  A valid vehicle file is printed by ``uvms describe`` with finite numbers only, and a scenario with it is built.

The fields are enumerated from the pydantic models themselves, so a new field is fuzzed without editing this
file (a field of a type the fuzzer does not know fails :func:`test_every_field_has_a_known_shape`).
"""

from __future__ import annotations

import copy
import json
import math
import re
import traceback
import types
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Annotated, Any, Literal, Union, get_args, get_origin

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from pydantic import BaseModel

from uvms import load_vehicle
from uvms.configfile import field_path, read_toml
from uvms.errors import ConfigError
from uvms.vision.optics import water_preset
from uvms.model.describe import describe_vehicle
from uvms.model.loader import resolve_vehicle_path
from uvms.model.schema import VehicleSpec
from uvms.scenarios import SCENARIOS, build, packaged_path
from uvms.scenarios.config import ScenarioConfig, default_scenario_path, scenario_from_dict

INF_ALLOWED = {"simulation.max_speed_m_s", "simulation.max_rate_rad_s",  # documented "inf: off"
               "controller.compensation_freeze_threshold"}
RUN_OVERRIDES = ["simulation.duration_s=0.1", "simulation.stop_when_docked=false"]


def build_scenario(config):
    """Build a scenario's models the way a run does (the registry's builder of its kind, which checks what
    depends on the vehicle)."""
    return build(config)


def simulate_scenario(config: ScenarioConfig):
    """A complete run of a scenario (status and reason, never an exception but a ConfigError from the build)."""
    from uvms.scenarios.run import simulate

    return simulate(config)


# Bugs this fuzzer found outside the input validation, tolerated here until they are fixed (each names the
# function it is raised in, and the exception type): remove an entry with its fix.
KNOWN_BUGS: dict = {}  # (function, exception type): why; none known


def known_bug(exc: BaseException) -> str | None:
    """The entry of KNOWN_BUGS that ``exc`` is, if any."""
    frame = traceback.extract_tb(exc.__traceback__)[-1]
    return KNOWN_BUGS.get((frame.name, type(exc)))


def build_and_run(config: ScenarioConfig, run: bool) -> ConfigError | None:
    """Build the scenario (and with ``run``, run it): the ConfigError of the build, or None. A run ends with a
    status and a reason; a known bug ends the case."""
    try:
        build_scenario(config)
    except ConfigError as err:
        return err
    except Exception as exc:
        if known_bug(exc) is None:
            raise
        event(f"known bug: {known_bug(exc)}")
        return None
    if run:
        result = simulate_scenario(config)
        assert result.status in ("ok", "failed") and (result.status == "ok" or result.reason), result.reason
    return None


# --- the fields, from the models ------------------------------------------------------------------------------
ITEM = "[]"  # in a path: one entry of a list of tables (links, joints, thrusters)


@dataclass(frozen=True)
class Shape:
    """What a field holds: ``number``, ``integer``, ``bool``, ``string``, ``choice`` (a Literal), ``mapping`` (a
    free-form table), ``vector``
    (``length`` entries of ``element``, any number when ``length`` is None) or ``table`` (a section, or a list
    of tables when ``length`` is None)."""

    kind: str
    length: int | None = None
    element: Shape | None = None


def _strip(annotation) -> Any:
    """The annotation without ``Annotated`` metadata and ``| None``."""
    while True:
        origin = get_origin(annotation)
        if origin is Annotated:
            annotation = get_args(annotation)[0]
        elif origin in (Union, types.UnionType):
            args = [a for a in get_args(annotation) if a is not type(None)]
            if len(args) != 1:
                raise TypeError(f"the fuzzer does not know the union {annotation!r}")
            annotation = args[0]
        else:
            return annotation


def shape_of(annotation) -> Shape:
    a = _strip(annotation)
    origin = get_origin(a)
    if isinstance(a, type) and issubclass(a, BaseModel):
        return Shape("table", 1)
    for python_type, kind in ((bool, "bool"), (int, "integer"), (float, "number"), (str, "string")):
        if a is python_type:
            return Shape(kind)
    if origin is Literal:
        return Shape("choice")
    if origin is dict:  # a free-form table of the user's (a plug-in's options)
        return Shape("mapping")
    if origin is tuple:
        args = get_args(a)
        return Shape("vector", len(args), shape_of(args[0]))
    if origin is list:
        item = _strip(get_args(a)[0])
        if isinstance(item, type) and issubclass(item, BaseModel):
            return Shape("table", None)
        return Shape("vector", None, shape_of(item))
    raise TypeError(f"the fuzzer does not know the type {annotation!r}: teach shape_of about it")


def fields(model: type[BaseModel], prefix: tuple = ()) -> list[tuple[tuple, Shape]]:
    """Every field of ``model`` and of its sections (path, shape); a list of tables contributes its entries'
    fields under ``ITEM``."""
    out = []
    for name, info in model.model_fields.items():
        path = prefix + (name,)
        shape = shape_of(info.annotation)
        out.append((path, shape))
        if shape.kind == "table":
            a = _strip(info.annotation)
            out += fields(_strip(get_args(a)[0]), path + (ITEM,)) if shape.length is None else fields(a, path)
    return out


KIND_FIELDS = {kind: fields(cls.config_class) for kind, cls in SCENARIOS.items()}  # every kind's schema
SCENARIO_FIELDS = KIND_FIELDS["docking"]
VEHICLE_FIELDS = fields(VehicleSpec)


def dotted(path: tuple) -> str:
    """The field path as errors write it: ``links[2].mass_kg`` (``links[].mass_kg`` for any entry)."""
    return field_path(path).replace(f".{ITEM}", ITEM)


# --- the valid starting points --------------------------------------------------------------------------------
def plain(value):
    """Tuples as lists, recursively (what a TOML file holds)."""
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    return value


def scenario_base(kind: str = "docking") -> dict:
    """The packaged scenario of a kind with every value written out (``initial.velocity`` too)."""
    data = plain(scenario_from_dict(read_toml(packaged_path(SCENARIOS[kind].packaged_file))).model_dump())
    data["initial"]["velocity"] = [0.0] * 14
    if "hold" in data:  # station keeping: a held pose given (omitted, the start's is held)
        data["hold"] = {"position_m": [1.0, 1.5, 0.2], "rpy_deg": [0.0, 90.0, 30.0]}
    material = data["contact"]["material"]  # the optional materials written out
    for section, key in (("obstacle", "material"), ("dock", "station_material")):
        if section in data:
            data[section][key] = dict(material)
    for body in data["bodies"]:
        body["material"] = dict(material)
    if "obstacle" in data:  # an optional number written out (d_min_joint_rate_rad_s omitted: the IBVS bound)
        data["obstacle"]["d_min_joint_rate_rad_s"] = 0.15
    if "water" in data:  # the water's coefficients written out (omitted: the preset's, c for β_D and β_B)
        water = water_preset(data["water"]["preset"])
        for key, value in data["water"].items():
            if value is None:
                value = getattr(water, key)
                data["water"][key] = list(water.beam_attenuation_per_m) if value is None else \
                    (list(value) if isinstance(value, tuple) else value)
    return data


def vehicle_base() -> dict:
    """The built-in AIAUV with every optional value written out (the values the loader would compute)."""
    spec = VehicleSpec.model_validate(read_toml(resolve_vehicle_path("aiauv")))
    d = load_vehicle("aiauv").description
    data = plain(spec.model_dump())
    links = {link.name: link for link in d.links}
    for entry in data["links"]:
        link = links[entry["name"]]
        entry.update(mass_kg=link.mass_kg, cog_m=link.cog_m.tolist(), cob_m=link.cob_m.tolist(),
                     inertia_cog_kg_m2=link.inertia_cog_kg_m2.tolist(), added_mass=link.added_mass.tolist(),
                     linear_damping=link.linear_damping.tolist(), hydrodynamics=dict(data["hydrodynamics"]))
    for entry, joint in zip(data["joints"], d.joints):
        entry["offset_m"] = joint.offset_m.tolist()
    data["shapes"] = [{"name": "probe", "link": "link5", "kind": "sphere", "radius_m": 0.04, "half_length_m": None,
                       "half_extents_m": None,
                       "position_m": [0.42, 0.0, 0.0], "rotation": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]}]
    return data


KIND_BASE = {kind: scenario_base(kind) for kind in SCENARIOS}
SCENARIO_BASE = KIND_BASE["docking"]
VEHICLE_BASE = vehicle_base()


def _in_base(path: tuple, base: dict) -> bool:
    """Whether every list of tables on ``path`` has an entry in ``base`` (a field of a list that the base leaves
    empty, such as a vehicle's extra frames, has no entry to change)."""
    node = base
    for part in path:
        if part == ITEM:
            if not node:
                return False
            node = node[0]
        elif isinstance(node, dict) and part in node and node[part] is not None:
            node = node[part]
        else:
            return True  # (a field the base leaves out: the case sets it)
    return True


def get_at(data, path: tuple):
    for part in path:
        data = data[part]
    return data


def set_at(data, path: tuple, value, *, none_removes: bool = False) -> None:
    """``data[path] = value``; with ``none_removes``, None removes the key instead (a TOML file cannot hold
    None)."""
    node = get_at(data, path[:-1])
    if value is None and none_removes:
        node.pop(path[-1], None)
    else:
        node[path[-1]] = value


def concrete(path: tuple, data: dict, draw) -> tuple:
    """``path`` with each ITEM replaced by an index into the list it names."""
    out: tuple = ()
    for part in path:
        if part == ITEM:
            out += (draw(st.integers(0, len(get_at(data, out)) - 1)),)
        else:
            out += (part,)
    return out


# --- TOML writing (tomllib only reads): every table inline, on one line -----------------------------------------
def toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {toml_value(v)}" for k, v in value.items() if v is not None) + "}"
    raise TypeError(f"cannot write {value!r} as TOML")


def toml_text(data: dict) -> str:
    return "\n".join(f"{json.dumps(k)} = {toml_value(v)}" for k, v in data.items() if v is not None) + "\n"


# --- bad values ---------------------------------------------------------------------------------------------------
NAN, INF = math.nan, math.inf
BAD_NUMBERS = [NAN, INF, -INF, -1.0, 0.0, -1e300, 1e300, 1e12, 7]
WRONG_TYPES = ["abc", True, [], {}, None]
BAD_BY_KIND = {
    "number": BAD_NUMBERS + WRONG_TYPES,
    "integer": [-1, 0, 2**62, 1.5, 1e300, NAN, "abc", True, [], None],
    "bool": ["yes", 2, 1.0, [], None],
    "string": [1, 1.5, True, [], {}, None],
    "choice": ["bogus", "", 1, None],
    "table": ["abc", 1, [], {}, None],
    "mapping": ["abc", 1, [], True],
}


def _is_type_level(value) -> bool:
    """A value that is wrong on its own (not a finite number): its error must name the exact entry."""
    return not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value)


@st.composite
def mutation(draw, shape: Shape, current) -> tuple[tuple, Any]:
    """(index path below the field, bad value): a bad value for the whole field, or for one entry of a vector
    (recursively: one number of a matrix, or one of its rows)."""
    if shape.kind != "vector" or not isinstance(current, list) or not current:
        return (), draw(st.sampled_from(BAD_BY_KIND.get(shape.kind, BAD_BY_KIND["number"])))
    how = draw(st.sampled_from(["whole", "longer", "shorter", "entry"]))
    if how == "whole":
        return (), draw(st.sampled_from([[], "abc", 5.0, {}, None]))
    if how == "longer":
        return (), current + [current[-1]]
    if how == "shorter":
        return (), current[:-1]
    k = draw(st.integers(0, len(current) - 1))
    below, value = draw(mutation(shape.element, current[k]))
    return (k,) + below, "abc" if value is None else value  # an entry cannot be None in a TOML array


def expected_name(path: tuple, below: tuple, value) -> str:
    """What the error must name: the entry for a value that is wrong on its own (NaN, a string, a row of the
    wrong length), else the field (a finite number may make the whole vector wrong, e.g. a non-unit axis)."""
    return dotted(path + below) if below and _is_type_level(value) else dotted(path)


def assert_names(err: ConfigError, path: str) -> None:
    message = str(err)
    assert path in message, f"the error does not name {path!r}: {message!r}"
    assert "\n" not in message, f"not one line: {message!r}"


def finite_numbers(value, path: str = "") -> list[str]:
    """The paths of the non-finite floats in a model dump."""
    if isinstance(value, dict):
        return [p for k, v in value.items() for p in finite_numbers(v, f"{path}.{k}" if path else k)]
    if isinstance(value, (list, tuple)):
        return [p for i, v in enumerate(value) for p in finite_numbers(v, f"{path}[{i}]")]
    if isinstance(value, float) and not math.isfinite(value):
        return [path]
    return []


# --- the scenario -------------------------------------------------------------------------------------------------
@st.composite
def scenario_case(draw, kind: str = "docking"):
    path, shape = draw(st.sampled_from(KIND_FIELDS[kind]))
    base = KIND_BASE[kind]
    below, value = draw(mutation(shape, get_at(base, path)))
    data = copy.deepcopy(base)
    set_at(data, path + below, value)
    return data, expected_name(path, below, value), dotted(path), value


@settings(max_examples=1500, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=scenario_case(), run=st.booleans())
def test_fuzz_scenario_fields(case, run):
    check_scenario_case(case, run)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=scenario_case("station_keeping"), run=st.booleans())
def test_fuzz_station_keeping_fields(case, run):
    check_scenario_case(case, run)


def check_scenario_case(case, run):
    """A mutated scenario file: a one-line ConfigError naming the field, or a config that builds and runs."""
    data, named, field, value = case
    try:
        config = scenario_from_dict(data)
    except ConfigError as err:
        assert_names(err, named)
        return
    bad = [p for p in finite_numbers(config.model_dump()) if p not in INF_ALLOWED]
    assert not bad, f"{field} = {value!r} gave a valid config with non-finite numbers at {bad}"
    if field == "simulation.duration_s":  # a valid duration is not shortened: only build it
        run = False
    err = build_and_run(scenario_from_dict(data, RUN_OVERRIDES), run)
    if err is not None:
        assert_names(err, field)


# --- the vehicle --------------------------------------------------------------------------------------------------
@st.composite
def vehicle_case(draw):
    path, shape = draw(st.sampled_from([f for f in VEHICLE_FIELDS if _in_base(f[0], VEHICLE_BASE)]))
    path = concrete(path, VEHICLE_BASE, draw)
    below, value = draw(mutation(shape, get_at(VEHICLE_BASE, path)))
    data = copy.deepcopy(VEHICLE_BASE)
    set_at(data, path + below, value, none_removes=True)
    return data, expected_name(path, below, value), dotted(path), value


NON_FINITE_TEXT = re.compile(r"\b(nan|inf)\b", re.IGNORECASE)


@settings(max_examples=1000, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                   HealthCheck.function_scoped_fixture])
@given(case=vehicle_case(), build=st.integers(0, 3).map(lambda k: k == 0))
def test_fuzz_vehicle_fields(case, build, tmp_path):
    data, named, field, value = case
    path = Path(tmp_path) / "vehicle.toml"
    path.write_text(toml_text(data))
    try:
        text = describe_vehicle(str(path))
    except ConfigError as err:
        assert_names(err, named)
        return
    assert not NON_FINITE_TEXT.search(text), f"{field} = {value!r}: uvms describe prints\n{text}"
    if not build:  # a quarter of the valid vehicles: the scenario's build covers allocation, camera, d_min
        return
    # the vehicle is valid; the scenario with it may not be (no camera, thrusters that do not span the base, an
    # unbounded d_min): the build then ends in a one-line ConfigError, which may name a field of the scenario
    config = scenario_from_dict(SCENARIO_BASE, [f"vehicle.name={json.dumps(str(path))}"] + RUN_OVERRIDES)
    err = build_and_run(config, run=True)
    if err is not None:
        assert "\n" not in str(err), str(err)


# --- every field, deterministically -------------------------------------------------------------------------------
def test_every_field_has_a_known_shape():
    """shape_of raises for a type the fuzzer does not know; the fields it found include the nested ones."""
    assert {"obstacle.center_m", "simulation.dt_s", "controller.camera_damping"} <= {
        dotted(p) for p, _ in SCENARIO_FIELDS}
    assert {"links[].added_mass", "links[].hydrodynamics.surge_drag_coefficient", "thrusters[].direction",
            "camera.rotation"} <= {dotted(p) for p, _ in VEHICLE_FIELDS}


def number_entries(fields_, lengths: dict | None = None) -> list[tuple[tuple, str]]:
    """(path of one number, its field's name) for every number field and the first number of every vector
    field; the first entry of each list of tables. ``lengths`` (if given) receives the length of each vector
    of fixed length, by the path of its first number."""
    out = []
    for path, shape in fields_:
        path = tuple(0 if p == ITEM else p for p in path)
        entry, element = path, shape
        while element.kind == "vector":
            if lengths is not None and element.length is not None:
                lengths[entry + (0,)] = element.length
            entry, element = entry + (0,), element.element
        if element.kind == "number":
            out.append((entry, dotted(path)))
    return out


@pytest.mark.parametrize("kind", sorted(SCENARIOS))
def test_every_scenario_number_rejects_nan_and_inf_but_the_documented_limits(kind):
    accepting_inf = set()
    for entry, field in number_entries(KIND_FIELDS[kind]):
        for value in (NAN, INF, -INF):
            data = copy.deepcopy(KIND_BASE[kind])
            set_at(data, entry, value)
            try:
                scenario_from_dict(data)
            except ConfigError as err:
                assert err.field == dotted(entry), str(err)
            else:
                assert value == INF, f"{dotted(entry)} accepts {value}"
                accepting_inf.add(field)
    assert accepting_inf == INF_ALLOWED


def test_every_vehicle_number_rejects_nan_and_inf(tmp_path):
    path = tmp_path / "vehicle.toml"
    length: dict = {}

    def filled(prefix: tuple, value):
        """The vector (or matrix) at ``prefix`` at its full length, every number ``value``."""
        n = length.get(prefix + (0,))
        return value if n is None else [filled(prefix + (0,), value) for _ in range(n)]

    for entry, _ in number_entries(VEHICLE_FIELDS, length):
        for value in (NAN, INF, -INF):
            data = copy.deepcopy(VEHICLE_BASE)
            node, left_out, empty = data, None, False
            for i, part in enumerate(entry):  # the vector (or matrix) that the base leaves out, if any
                if isinstance(node, list) and part >= len(node):  # a list of tables that the base leaves empty
                    empty = True
                    break
                if node[part] is None:
                    left_out = entry[:i + 1]
                    break
                node = node[part]
                if not isinstance(node, (dict, list)):
                    break
            if empty:
                continue
            if left_out is not None:
                set_at(data, left_out, filled(left_out, value))
            else:
                set_at(data, entry, value)
            path.write_text(toml_text(data))
            with pytest.raises(ConfigError) as info:
                load_vehicle(path)
            assert info.value.field == dotted(entry), str(info.value)


def test_the_fuzzers_starting_points_are_valid(tmp_path):
    """The written-out AIAUV is the built-in one; the written-out scenario is the packaged one."""
    path = tmp_path / "vehicle.toml"
    path.write_text(toml_text(VEHICLE_BASE))
    for a, b in zip(load_vehicle(path).arrays, load_vehicle("aiauv").arrays):
        assert a.shape == b.shape and abs(a - b).max() <= 1e-12 * max(1.0, abs(b).max())
    data = copy.deepcopy(SCENARIO_BASE)
    assert scenario_from_dict(data).initial.velocity == [0.0] * 14
    data["initial"]["velocity"] = None
    data["obstacle"]["material"] = data["dock"]["station_material"] = None  # written out by scenario_base
    data["obstacle"]["d_min_joint_rate_rad_s"] = None
    for body in data["bodies"]:
        body["material"] = None
    written = scenario_from_dict(data).water.water()
    data["water"] = {"preset": data["water"]["preset"]}
    preset = scenario_from_dict(data).water.water()  # the coefficients written out are the preset's (c for β)
    assert replace(written, direct_attenuation_per_m=None, backscatter_attenuation_per_m=None) == preset
    np.testing.assert_array_equal(written.beta_direct_per_m, preset.beta_direct_per_m)
    np.testing.assert_array_equal(written.beta_backscatter_per_m, preset.beta_backscatter_per_m)
    assert scenario_from_dict(data) == scenario_from_dict(read_toml(default_scenario_path()))
