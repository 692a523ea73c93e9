"""The sweep folder: ``sweep.json`` (which sweep this is) and ``rows/NNNNNN.json`` (one file per finished run).

Nothing mixed: ``sweep.json`` records the sweep's identity, its resolved content (the base scenario with every
``--set`` applied, the overrides, the variations, the number of runs and the seed), and a resume into the folder
is refused unless its identity is the same, whatever path the config file was given by. Nothing lost: every row
is written atomically (:mod:`uvms.atomic`), and on resume a row file that cannot be read is reported and its run
done again.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path

from uvms.atomic import write_text_atomic
from uvms.errors import ConfigError

FORMAT = 2  # of sweep.json; 1 (no "sweep_id") recorded the config file's path, not its content
IDENTITY_KEYS = ("runs", "seed", "variations", "overrides", "scenario")
_LABELS = {"runs": "--runs", "seed": "--seed", "variations": "--vary", "overrides": "--set"}


def row_name(index: int) -> str:
    """The file name of run ``index``'s row (``000042.json``)."""
    return f"{index:06d}.json"


def write_row(rows_dir: Path, row: dict) -> None:
    """Write one finished run's row atomically: a reader (or a resume) never sees a part of it."""
    write_text_atomic(rows_dir / row_name(row["index"]), json.dumps(row) + "\n")


def check_folder(out: Path, identity: dict) -> bool:
    """Refuse a folder that holds another sweep; return whether it already holds this one (its ``sweep.json``).

    A ConfigError on ``--out`` names what differs (``simulation.duration_s is 50.0 there, 20.0 here``)."""
    plan_file = out / "sweep.json"
    allowed = "an empty folder, or the same sweep to resume it"
    if not plan_file.exists():
        rows = out / "rows"
        if rows.is_dir() and any(not p.name.startswith(".") for p in rows.iterdir()):
            raise ConfigError("--out", f"{rows} holds files but {plan_file} is missing, so they cannot be "
                              "checked against this sweep", allowed)
        return False
    try:
        previous = json.loads(plan_file.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError("--out", f"{plan_file} cannot be read ({exc})", allowed) from None
    if not isinstance(previous, dict) or "sweep_id" not in previous:
        raise ConfigError("--out", f"{plan_file} was written by an older uvms, which did not record the resolved "
                          "scenario: its rows cannot be checked against this sweep", "a new folder")
    old = {k: previous.get(k) for k in IDENTITY_KEYS}
    if old != identity:
        diff = "; ".join(differences(old, identity)[:3])
        raise ConfigError("--out", f"{out} holds a different sweep ({plan_file}): {diff}", allowed)
    return True


def write_identity(out: Path, identity: dict, sweep_id: str, config_path: str | None) -> None:
    """Write ``sweep.json`` (atomically): the identity, its hash, and for the reader the config path as given."""
    data = {"format": FORMAT, "sweep_id": sweep_id, "config_path": config_path, **identity}
    write_text_atomic(out / "sweep.json", json.dumps(data, indent=2) + "\n")


def differences(old: dict, new: dict, prefix: str = "") -> list[str]:
    """What differs between two identities, as ``KEY is A there, B here`` (scenario keys dotted, options by flag)."""
    out = []
    for key in list(dict.fromkeys([*old, *new])):
        a, b = old.get(key), new.get(key)
        if a == b:
            continue
        path = f"{prefix}.{key}" if prefix else key
        if isinstance(a, dict) and isinstance(b, dict):
            out += differences(a, b, path)
            continue
        label = _LABELS.get(path, path.removeprefix("scenario.") if path != "scenario" else "the scenario")
        out.append(f"{label} is {json.dumps(a)} there, {json.dumps(b)} here")
    return out


def read_rows(rows_dir: Path, tasks: Sequence, required: Sequence[str],
              notify: Callable[[str], None]) -> tuple[dict[int, dict], list[int]]:
    """The rows already finished in ``rows_dir``, by index, and the indices whose row file cannot be read.

    A row counts when its file name is its index's, it is a JSON object with this run's index and seed, a status and
    every field of ``required``. Anything else is reported through ``notify``: an unreadable row (its run will be
    done again), or a stray file (ignored). Hidden files (an interrupted atomic write) are skipped silently."""
    done: dict[int, dict] = {}
    unreadable: list[int] = []
    if not rows_dir.is_dir():
        return done, unreadable
    by_name = {row_name(t.index): t for t in tasks}
    for path in sorted(rows_dir.iterdir()):
        if path.name.startswith("."):
            continue
        task = by_name.get(path.name)
        if task is None:
            notify(f"ignoring {path}: not the row of a run of this sweep (rows/NNNNNN.json, one per run)")
            continue
        row, problem = _read_row(path, task, required)
        if problem:
            notify(f"{path} cannot be read ({problem}): run {task.index} will be done again")
            unreadable.append(task.index)
        else:
            done[task.index] = row
    return done, unreadable


def _read_row(path: Path, task, required: Sequence[str]) -> tuple[dict | None, str | None]:
    try:
        row = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        return None, f"not valid JSON: {exc}"
    if not isinstance(row, dict):
        return None, "not a JSON object"
    if row.get("index") != task.index or row.get("seed") != task.seed:
        return None, f"it holds index {row.get('index')!r}, seed {row.get('seed')!r}, not run {task.index}'s"
    if row.get("status") not in ("ok", "failed"):
        return None, f"status {row.get('status')!r}"
    missing = [k for k in required if k not in row]
    if missing:
        return None, f"fields missing: {', '.join(missing)}"
    return row, None
