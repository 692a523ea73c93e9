"""``uvms convert SOURCE DEST``: a vehicle (a packaged name, a TOML, URDF or xacro file) written as a URDF or a
vehicle TOML file, the destination's extension choosing which."""

from __future__ import annotations

from pathlib import Path

from uvms.errors import ConfigError
from uvms.model.loader import load_description
from uvms.model.toml_export import to_toml
from uvms.model.urdf_export import HYDRO_DIALECTS, to_urdf

FORMATS = (".urdf", ".toml")


def convert(source: str | Path, dest: str | Path, hydro: str = "uuv") -> Path:
    """Write ``source`` to ``dest`` (``.urdf``: with the ``hydro`` dialect's blocks; ``.toml``: a vehicle file)."""
    dest = Path(dest)
    if dest.suffix not in FORMATS:
        raise ConfigError("DEST", f"{dest.name!r} has the extension {dest.suffix!r}",
                          f"a file name ending in {' or '.join(FORMATS)}")
    if hydro not in HYDRO_DIALECTS:
        raise ConfigError("--hydro", f"got {hydro!r}", "'uuv' or 'gz'")
    description = load_description(source)
    text = to_urdf(description, hydro) if dest.suffix == ".urdf" else to_toml(description)
    try:
        dest.write_text(text)
    except OSError as exc:
        raise ConfigError("DEST", f"cannot write {dest}: {exc.strerror}", "a writable path") from None
    return dest
