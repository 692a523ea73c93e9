"""The hydrodynamic and thruster plugin blocks of a URDF, read in each dialect's own frame and signs.

Everything returned is in the **URDF link frame (FLU)**, about the link origin, in uvms's positive convention
(the added mass M_A ⪰ 0; the damping force −D ν − diag(d) |ν| ν with D and d ≥ 0 on their diagonals);
:mod:`uvms.model.urdf` then converts to FRD.

**UUV Simulator** (Manhães et al. 2016, Gazebo classic), one ``<plugin>`` whose file name holds
``underwater_object``, with ``<fluid_density>`` and one ``<link name=…>`` per body:

* ``<volume>`` [m³], ``<neutrally_buoyant>`` (1: the volume makes buoyancy equal weight);
* ``<center_of_buoyancy>``: relative to the link's centre of gravity (its ``<inertial>`` origin), in the link's
  (FLU) axes, as the plugin applies the buoyancy force;
* ``<hydrodynamic_model>`` of ``<type>fossen</type>``: ``<added_mass>`` (36 values, row-major, positive M_A),
  ``<linear_damping>`` (6 or 36) and ``<quadratic_damping>`` (6 or 36, of which UUV Simulator uses the diagonal),
  written as Fossen derivatives (negative: X_u, X_u|u| …). The plugin evaluates them on the velocity turned to
  FRD (y and z negated), so the matrices are FRD and are turned to FLU here.

**gz-sim's Hydrodynamics system**, one ``<plugin>`` per link with ``<link_name>`` and ``<water_density>``, and
signed Fossen derivatives in the link frame (FLU): added mass ``xDotU`` … ``nDotR`` (M_A = −[·]), linear
damping ``xU`` … ``nR`` and their cross terms (``xV`` …; D = −[·]), quadratic damping ``xUabsU`` … ``nRabsR``
(d = −[·]; the legacy names ``xUU`` … load too). Quadratic cross terms (``xUabsV`` …) have no per-DOF form and are
refused. gz-sim takes buoyancy from the collision volume (its Buoyancy system), so a link's volume and centre of
buoyancy come from its collision shapes unless a ``<uvms:buoyancy>`` element gives them. ``<fluid_added_mass>``
inside a link's ``<inertial>`` (SDF 1.11: ``xx xy … rr``, positive, about the link origin) is read as well.

**uvms extensions** (namespace :data:`UVMS_NS`, ignored by other tools): ``<uvms:strip_drag>`` in a link's block
makes the link a cylinder with strip-theory drag; ``<uvms:buoyancy volume_m3 cob_m>`` (link frame, about the
origin) in a gz block; ``<uvms:thruster time_constant_s>`` in a gz thruster block.

**Thrusters**: UUV Simulator's thruster plugin (``<jointName>``, ``<linkName>``, ``<thrustMin>``,
``<thrustMax>``, a ``<dynamics>`` of type ``FirstOrder`` with ``<timeConstant>``) and gz-sim's Thruster system
(``<joint_name>``, ``<max_thrust_cmd>``, ``<min_thrust_cmd>``). Both push along the joint's axis.
"""

from __future__ import annotations

import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import numpy as np

from uvms.errors import ConfigError
from uvms.model.urdf_frames import matrix6

UVMS_NS = "urn:uvms:urdf:1"
FORCES = "xyzkmn"
STATES = "UVWPQR"
UUV_DEFAULT_DENSITY = 1028.0  # UUV Simulator's default fluid_density
SYMMETRY_TOLERANCE = 1e-3  # relative: added mass this close to symmetric is symmetrized
ROUND_OFF = 1e-12  # relative: an asymmetry this small is the round-off of a printed matrix, symmetrized silently


def uvms_tag(name: str) -> str:
    return f"{{{UVMS_NS}}}{name}"


@dataclass
class LinkHydro:
    """One link's hydrodynamics as a block gives them (FLU, about the link origin, positive convention)."""

    element: str  # where they come from, for messages
    volume_m3: float | None = None
    cob_m: np.ndarray | None = None  # link frame
    added_mass: np.ndarray | None = None
    linear_damping: np.ndarray | None = None
    quadratic_damping: np.ndarray | None = None
    strip: dict | None = None  # the attributes of <uvms:strip_drag>
    buoyancy_from_collisions: bool = False  # gz-sim: volume and centre of buoyancy from the collision shapes


@dataclass
class ThrusterBlock:
    element: str
    joint: str | None = None
    link: str | None = None
    max_thrust_N: float | None = None
    max_reverse_thrust_N: float | None = None
    time_constant_s: float | None = None


@dataclass
class Dialects:
    """What the plugin blocks of one file say."""

    name: str | None = None  # "uuv", "gz" or None (no hydrodynamic block)
    fluid_density_kg_m3: float | None = None
    links: dict[str, LinkHydro] = field(default_factory=dict)
    thrusters: list[ThrusterBlock] = field(default_factory=list)


# --- small readers -----------------------------------------------------------------------------------------------
def numbers_of(text: str | None, element: str, counts: tuple[int, ...]) -> np.ndarray:
    values = (text or "").split()
    try:
        array = np.array([float(v) for v in values])
    except ValueError:
        raise ConfigError(element, f"{text!r} is not a list of numbers", "numbers separated by spaces") from None
    if len(array) not in counts or not np.isfinite(array).all():
        raise ConfigError(element, f"{len(array)} values", f"{' or '.join(map(str, counts))} finite numbers")
    return array


def number_of(element: ET.Element | None, where: str) -> float | None:
    if element is None:
        return None
    return float(numbers_of(element.text, where, (1,))[0])


def kind_of(plugin: ET.Element) -> str | None:
    """'uuv_hydro', 'gz_hydro', 'uuv_thruster', 'gz_thruster' or None (another plugin)."""
    filename = plugin.get("filename", "").lower()
    name = plugin.get("name", "").lower()
    if "underwater_object" in filename:
        return "uuv_hydro"
    if "hydrodynamics" in filename or name.endswith("::hydrodynamics"):
        return "gz_hydro"
    if "thruster" in filename:
        return "uuv_thruster" if "uuv" in filename else "gz_thruster"
    if name.endswith("::thruster"):
        return "gz_thruster"
    return None


def symmetric_added_mass(A: np.ndarray, element: str, entry_names) -> np.ndarray:
    """A symmetrized if it is symmetric within :data:`SYMMETRY_TOLERANCE` of its largest entry (a warning names
    the entries); a ConfigError beyond that."""
    scale = float(np.abs(A).max())
    if scale == 0.0:
        return A
    gap = np.abs(A - A.T) / scale
    if gap.max() > SYMMETRY_TOLERANCE:
        i, j = np.unravel_index(int(np.argmax(gap)), gap.shape)
        raise ConfigError(element, f"the added mass is not symmetric: {entry_names(i, j)} = {A[i, j]:g} but "
                          f"{entry_names(j, i)} = {A[j, i]:g} ({gap[i, j]:.2g} of the largest entry)",
                          f"a symmetric matrix (within {SYMMETRY_TOLERANCE:g} of its largest entry, which uvms "
                          "symmetrizes)")
    if gap.max() > ROUND_OFF:
        pairs = [f"{entry_names(i, j)}/{entry_names(j, i)}" for i in range(6) for j in range(i + 1, 6)
                 if gap[i, j] > ROUND_OFF]
        warnings.warn(f"{element}: the added mass is not exactly symmetric ({', '.join(pairs)}); uvms uses "
                      "(A + A^T)/2", stacklevel=4)
    return 0.5 * (A + A.T)


def _dissipative_diagonal(values: np.ndarray, element: str, what: str) -> None:
    """Damping written as Fossen derivatives is negative on the diagonal: a positive one adds energy."""
    if (np.diag(values) if values.ndim == 2 else values).max() > 0.0:
        raise ConfigError(element, f"a positive {what} derivative on the diagonal (it would add energy)",
                          "Fossen derivatives, negative for damping (e.g. X_u = -13.7)")


def strip_attributes(element: ET.Element | None, where: str) -> dict | None:
    if element is None:
        return None
    keys = ("length_m", "radius_m", "cross_flow_drag_coefficient", "surge_drag_coefficient",
            "roll_drag_coefficient")
    missing = [k for k in keys if element.get(k) is None]
    if missing:
        raise ConfigError(f"{where}/uvms:strip_drag", f"missing {', '.join(missing)}", ", ".join(keys))
    out = {k: float(numbers_of(element.get(k), f"{where}/uvms:strip_drag@{k}", (1,))[0]) for k in keys}
    if element.get("strips") is not None:
        out["strips"] = int(element.get("strips"))
    return out


# --- UUV Simulator ----------------------------------------------------------------------------------------------
def _uuv_entry(i: int, j: int) -> str:
    return f"added_mass[{6 * i + j}] (row {i}, column {j})"


def _uuv_matrix(element: ET.Element | None, where: str, counts=(6, 36)) -> np.ndarray | None:
    if element is None:
        return None
    values = numbers_of(element.text, where, counts)
    return np.diag(values) if len(values) == 6 else values.reshape(6, 6)


def read_uuv_link(block: ET.Element, where: str, com_m: np.ndarray, mass_kg: float, density: float) -> LinkHydro:
    hydro = LinkHydro(element=where)
    hydro.volume_m3 = number_of(block.find("volume"), f"{where}/volume")
    if (block.findtext("neutrally_buoyant") or "0").strip() in ("1", "true"):
        hydro.volume_m3 = mass_kg / density
    cob = block.find("center_of_buoyancy")
    relative = numbers_of(cob.text, f"{where}/center_of_buoyancy", (3,)) if cob is not None else np.zeros(3)
    hydro.cob_m = com_m + relative
    model = block.find("hydrodynamic_model")
    if model is not None:
        where_model = f"{where}/hydrodynamic_model"
        kind = (model.findtext("type") or "").strip()
        if kind != "fossen":
            raise ConfigError(f"{where_model}/type", f"{kind!r}", "'fossen' (uvms reads the Fossen matrices; "
                              "the sphere, cylinder, spheroid and box models compute them from a shape)")
        A = _uuv_matrix(model.find("added_mass"), f"{where_model}/added_mass", (36,))
        if A is not None:
            hydro.added_mass = matrix6(symmetric_added_mass(A, f"{where_model}/added_mass", _uuv_entry))
        lin = _uuv_matrix(model.find("linear_damping"), f"{where_model}/linear_damping")
        if lin is not None:
            _dissipative_diagonal(lin, f"{where_model}/linear_damping", "linear damping")
            hydro.linear_damping = matrix6(-lin)
        forward = _uuv_matrix(model.find("linear_damping_forward_speed"),
                              f"{where_model}/linear_damping_forward_speed")
        if forward is not None and forward.any():
            raise ConfigError(f"{where_model}/linear_damping_forward_speed", "non-zero",
                              "zeros (damping proportional to the forward speed has no uvms form)")
        quad = _uuv_matrix(model.find("quadratic_damping"), f"{where_model}/quadratic_damping")
        if quad is not None:
            if (quad - np.diag(np.diag(quad))).any():
                warnings.warn(f"{where_model}/quadratic_damping: off-diagonal entries are ignored (UUV Simulator "
                              "uses the diagonal too)", stacklevel=3)
            _dissipative_diagonal(np.diag(quad), f"{where_model}/quadratic_damping", "quadratic damping")
            hydro.quadratic_damping = -np.diag(quad)
        hydro.strip = strip_attributes(model.find(uvms_tag("strip_drag")), where_model)
    if hydro.strip is None:
        hydro.strip = strip_attributes(block.find(uvms_tag("strip_drag")), where)
    return hydro


# --- gz-sim -------------------------------------------------------------------------------------------------------
def _gz_value(plugin: ET.Element, names: tuple[str, ...], where: str) -> float:
    for name in names:
        element = plugin.find(name)
        if element is not None:
            if name != names[0]:
                warnings.warn(f"{where}/{name}: a legacy name (gz-sim reads it as <{names[0]}>)", stacklevel=4)
            return float(numbers_of(element.text, f"{where}/{name}", (1,))[0])
    return 0.0


def read_gz_plugin(plugin: ET.Element, where: str) -> LinkHydro:
    hydro = LinkHydro(element=where, buoyancy_from_collisions=True)
    A = np.array([[_gz_value(plugin, (f"{f}Dot{s}",), where) for s in STATES] for f in FORCES])
    if (plugin.findtext("disable_added_mass") or "").strip().lower() in ("1", "true"):
        A = np.zeros((6, 6))
    if A.any():
        names = lambda i, j: f"{FORCES[i]}Dot{STATES[j]}"
        hydro.added_mass = -symmetric_added_mass(A, where, names)
    lin = np.array([[_gz_value(plugin, (f"{f}{s}",), where) for s in STATES] for f in FORCES])
    if lin.any():
        _dissipative_diagonal(lin, where, "linear damping (xU ... nR)")
        hydro.linear_damping = -lin
    quad = np.zeros(6)
    for i, f in enumerate(FORCES):
        for j, s in enumerate(STATES):
            for k, s2 in enumerate(STATES):
                value = _gz_value(plugin, (f"{f}{s}abs{s2}", f"{f}{s}{s2}"), where)
                if value and not i == j == k:
                    raise ConfigError(f"{where}/{f}{s}abs{s2}", f"{value:g}: a quadratic cross term",
                                      "quadratic damping per DOF only (xUabsU, yVabsV, ... nRabsR)")
                if i == j == k:
                    quad[i] = value
    if quad.any():
        _dissipative_diagonal(quad, where, "quadratic damping (xUabsU ... nRabsR)")
        hydro.quadratic_damping = -quad
    if (plugin.findtext("disable_coriolis") or "").strip().lower() in ("1", "true"):
        warnings.warn(f"{where}: disable_coriolis is ignored: uvms keeps the added mass inside M, so its Coriolis "
                      "and Munk terms come with it", stacklevel=3)
    buoyancy = plugin.find(uvms_tag("buoyancy"))
    if buoyancy is not None:
        hydro.buoyancy_from_collisions = False
        hydro.volume_m3 = float(numbers_of(buoyancy.get("volume_m3"), f"{where}/uvms:buoyancy@volume_m3", (1,))[0])
        hydro.cob_m = numbers_of(buoyancy.get("cob_m", "0 0 0"), f"{where}/uvms:buoyancy@cob_m", (3,))
    hydro.strip = strip_attributes(plugin.find(uvms_tag("strip_drag")), where)
    return hydro


FLUID_ADDED_MASS = ("xx", "xy", "xz", "xp", "xq", "xr", "yy", "yz", "yp", "yq", "yr", "zz", "zp", "zq", "zr",
                    "pp", "pq", "pr", "qq", "qr", "rr")


def fluid_added_mass(inertial: ET.Element, where: str) -> np.ndarray | None:
    """SDF's ``<fluid_added_mass>`` (upper triangle, positive, link frame about the origin) as a 6×6 matrix."""
    element = inertial.find("fluid_added_mass")
    if element is None:
        return None
    axes = "xyzpqr"
    A = np.zeros((6, 6))
    for key in FLUID_ADDED_MASS:
        value = number_of(element.find(key), f"{where}/fluid_added_mass/{key}") or 0.0
        i, j = axes.index(key[0]), axes.index(key[1])
        A[i, j] = A[j, i] = value
    return A


# --- thrusters ----------------------------------------------------------------------------------------------------
def read_thruster(plugin: ET.Element, kind: str, where: str) -> ThrusterBlock:
    block = ThrusterBlock(element=where)
    if kind == "uuv_thruster":
        block.joint = (plugin.findtext("jointName") or "").strip() or None
        block.link = (plugin.findtext("linkName") or "").strip() or None
        high = number_of(plugin.find("thrustMax"), f"{where}/thrustMax")
        low = number_of(plugin.find("thrustMin"), f"{where}/thrustMin")
        dynamics = plugin.find("dynamics")
        if dynamics is not None and (dynamics.findtext("type") or "").strip() == "FirstOrder":
            block.time_constant_s = number_of(dynamics.find("timeConstant"), f"{where}/dynamics/timeConstant")
        elif dynamics is not None and (dynamics.findtext("type") or "").strip() == "ZeroOrder":
            block.time_constant_s = 0.0
    else:
        block.joint = (plugin.findtext("joint_name") or "").strip() or None
        high = number_of(plugin.find("max_thrust_cmd"), f"{where}/max_thrust_cmd")
        low = number_of(plugin.find("min_thrust_cmd"), f"{where}/min_thrust_cmd")
        extra = plugin.find(uvms_tag("thruster"))
        if extra is not None and extra.get("time_constant_s") is not None:
            block.time_constant_s = float(numbers_of(extra.get("time_constant_s"),
                                                     f"{where}/uvms:thruster@time_constant_s", (1,))[0])
    if high is not None and high < 1e15:  # UUV Simulator's default 1e16 means "no limit"
        block.max_thrust_N = high
    if low is not None and low > -1e15:
        block.max_reverse_thrust_N = -low
    for key in ("max_thrust_N", "max_reverse_thrust_N"):
        value = getattr(block, key)
        if value is not None and value <= 0.0:
            raise ConfigError(where, f"the {'forward' if key == 'max_thrust_N' else 'reverse'} thrust limit is "
                              f"{value:g} N", "a thruster that pushes both ways: max > 0 > min")
    if block.joint is None and block.link is None:
        raise ConfigError(where, "names no joint", "a thruster plugin with its joint (jointName / joint_name)")
    return block


# --- the whole file -----------------------------------------------------------------------------------------------
def read_dialects(root: ET.Element, coms: dict[str, np.ndarray], masses: dict[str, float]) -> Dialects:
    """The hydrodynamic and thruster blocks of a parsed URDF (``coms``/``masses``: each link's centre of mass in
    its frame and its mass, which UUV Simulator's centre of buoyancy and neutral buoyancy refer to)."""
    out = Dialects()
    densities: list[tuple[float, str]] = []
    for n, plugin in enumerate(root.iter("plugin")):
        kind = kind_of(plugin)
        where = f"plugin[{n}] {plugin.get('name', '')!r}"
        if kind in ("uuv_hydro", "gz_hydro"):
            dialect = kind.split("_")[0]
            if out.name not in (None, dialect):
                raise ConfigError(where, f"a {dialect} hydrodynamics block in a file with {out.name} blocks",
                                  "one dialect per file (UUV Simulator or gz-sim)")
            out.name = dialect
        if kind == "uuv_hydro":
            density = number_of(plugin.find("fluid_density"), f"{where}/fluid_density") or UUV_DEFAULT_DENSITY
            densities.append((density, where))
            for block in plugin.findall("link"):
                name = block.get("name", "")
                if name not in coms:
                    raise ConfigError(f"{where}/link", f"unknown link {name!r}", f"one of {sorted(coms)}")
                out.links[name] = read_uuv_link(block, f"{where}/link {name!r}", coms[name], masses[name], density)
        elif kind == "gz_hydro":
            name = (plugin.findtext("link_name") or "").strip()
            if name not in coms:
                raise ConfigError(f"{where}/link_name", f"unknown link {name!r}", f"one of {sorted(coms)}")
            density = number_of(plugin.find("water_density"), f"{where}/water_density")
            if density is None:
                density = number_of(plugin.find("waterDensity"), f"{where}/waterDensity")
            if density is not None:
                densities.append((density, where))
            if name in out.links:
                raise ConfigError(where, f"a second hydrodynamics block for link {name!r}", "one per link")
            out.links[name] = read_gz_plugin(plugin, f"{where} (link {name!r})")
        elif kind in ("uuv_thruster", "gz_thruster"):
            out.thrusters.append(read_thruster(plugin, kind, where))
    if densities:
        value, first = densities[0]
        for other, where in densities[1:]:
            if other != value:
                raise ConfigError(where, f"fluid density {other:g} kg/m^3 but {value:g} in {first}",
                                  "one fluid density for the vehicle")
        out.fluid_density_kg_m3 = value
    return out
