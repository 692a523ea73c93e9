"""The colours of every figure and of the replay page, as plain data (no matplotlib here, so the replay page is
built without importing it).

The paper: feature points p blue, desired p* red; Fig. 5: d_r green, d_min red.
"""

from __future__ import annotations

FEATURE = "tab:blue"
DESIRED = "tab:red"
SAFETY_LIMIT = "tab:green"  # d_r, the actual safety limit
SET_BOUND = "tab:red"  # d_min, the set-based constraint
DISTANCE = "black"  # σ_obs
ACTIVE = "tab:orange"  # obstacle task active (shading)
BASE_PATH = "tab:blue"
CAMERA_PATH = "tab:purple"
VEHICLE = "#d98c00"  # Eelume-like yellow-orange
JOINT_DOT = "#5a3d00"
STATION = "0.45"
OBSTACLE = "tab:red"

# One colour per index, shared by thrusters, joint torques and joint angles (θ_i and τ_i share a colour).
INDEXED = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22",
           "#7f7f7f")

_NAMED = {"tab:blue": "#1f77b4", "tab:orange": "#ff7f0e", "tab:green": "#2ca02c", "tab:red": "#d62728",
          "tab:purple": "#9467bd", "black": "#000000", "white": "#ffffff", "gold": "#ffd700"}


def indexed_color(i: int) -> str:
    """Colour of channel i (0-based)."""
    return INDEXED[i % len(INDEXED)]


def hex_color(color: str) -> str:
    """'#rrggbb' of a colour of this module: a hex string, a name of ``_NAMED``, or a grey level '0.45'."""
    if color.startswith("#"):
        return color.lower()
    if color in _NAMED:
        return _NAMED[color]
    level = round(255 * float(color))
    return f"#{level:02x}{level:02x}{level:02x}"
