"""A run folder as a ROS 2 bag (rosbag2, MCAP storage) for ``ros2 bag play``, RViz and Foxglove.

``write_ros2_bag(run_dir, out)`` reads the run folder (:mod:`uvms.export.runfolder`: the log, the scene, the
vehicle named in the config; no scenario is rebuilt) and writes the bag folder ``out`` (``metadata.yaml`` and
``out.mcap``) with rosbags, and a Foxglove layout beside it (:mod:`uvms.export.foxglove`). What it holds:

* standard ROS 2 message types only (std_msgs, geometry_msgs, sensor_msgs, tf2_msgs, nav_msgs, rosgraph_msgs,
  visualization_msgs), whose Humble and Jazzy definitions are the same;
* rosbag2 metadata version 8: Humble's rosbag2 reads a topic's QoS offers only as the text that version 8 writes
  (version 9 writes a YAML list, which Humble cannot read); Jazzy reads both;
* frames as REP 103 and REP 105 have them: the ENU world ``world``, the FLU ``base_link`` (:mod:`uvms.export.robot`),
  the URDF's link names (:func:`uvms.model.urdf_export.to_urdf`);
* stamps: t_s after :data:`~uvms.export.topics.EPOCH_NS` (2000-01-01T00:00:00Z), to the nanosecond; every message's
  log time is its stamp, and the messages are written in time order (latched topics first, at the first row).

``decimate`` N keeps every N-th row of the log (the first, then every N-th, and the last); the camera's frames are
all kept. ``docs/ros2.md`` lists the topics.
"""

from __future__ import annotations

import heapq
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uvms.errors import ConfigError
from uvms.export import topics as topic_builders
from uvms.export.robot import RobotTree
from uvms.export.ros import rosbags
from uvms.export.runfolder import RunFolder
from uvms.export.topics import Export, Topic, stamps_ns
from uvms.model.urdf_export import to_urdf

METADATA_VERSION = 8
"""rosbag2's metadata version: 8, which Humble and Jazzy both play (see the module's docstring)."""


@dataclass(frozen=True)
class BagReport:
    """What :func:`write_ros2_bag` wrote: the bag folder, its MCAP file, the Foxglove layout (None: not
    written), the messages per topic, and the rows of the log exported."""

    path: Path
    mcap: Path
    layout: Path | None
    counts: dict[str, int]
    rows: int

    @property
    def messages(self) -> int:
        return sum(self.counts.values())


def exported_rows(n_rows: int, decimate: int) -> np.ndarray:
    """The rows kept of ``n_rows``: 0, N, 2N, ... and the last."""
    if n_rows == 0:
        return np.zeros(0, dtype=int)
    return np.unique(np.append(np.arange(0, n_rows, decimate), n_rows - 1))


def write_ros2_bag(run_dir: str | Path, out: str | Path, decimate: int = 1, *, layout: bool = True,
                   force: bool = False) -> BagReport:
    """Write the run folder ``run_dir`` as the ROS 2 bag folder ``out`` (which must not exist, unless ``force``:
    then an earlier bag folder there is replaced), keeping every ``decimate``-th row; and, with ``layout``, the
    Foxglove layout ``foxglove_layout.json`` into the run folder. Input errors (not a run folder, a bad
    ``decimate``, ``out`` taken, rosbags missing) are :class:`~uvms.errors.ConfigError`."""
    if isinstance(decimate, bool) or not isinstance(decimate, (int, np.integer)) or decimate < 1:
        raise ConfigError("--decimate", f"got {decimate!r}", "an integer ≥ 1 (1 keeps every row)")
    rb = rosbags()  # first: a missing extra is said before anything is read
    run = RunFolder.read(run_dir)
    out = Path(out)
    _check_out(out, force, replace=False)
    if run.n_rows == 0:
        raise ConfigError("RUN_DIR", f"{run.path / 'trajectory.csv'} has no rows", "a run that logged a period")
    model = run.vehicle()
    urdf = to_urdf(model)
    rows = exported_rows(run.n_rows, int(decimate))
    x = Export(run, rows, stamps_ns(run.column("t_s")[rows]), model, urdf, RobotTree(model, urdf), rb)
    topics = [t for build in topic_builders.BUILDERS for t in build(x)]
    _check_out(out, force)  # (an earlier bag is replaced only now that the new one is ready to be written)
    mcap = _write(out, x, topics)
    layout_path = None
    if layout:
        from uvms.export.foxglove import write_layout

        layout_path = write_layout(run, model, topics, run.path / "foxglove_layout.json")
    return BagReport(out, mcap, layout_path, {t.name: t.count for t in topics}, len(rows))


def check_bag_target(out: str | Path, *, force: bool = False) -> None:
    """Raise the :class:`~uvms.errors.ConfigError` that :func:`write_ros2_bag` would for ``out`` and for a
    missing rosbags, without reading anything: for a command that writes the bag at the end of a run, to say so
    before it simulates."""
    rosbags()
    _check_out(Path(out), force, replace=False)


def _check_out(out: Path, force: bool, replace: bool = True) -> None:
    if not out.exists():
        if not out.parent.is_dir():
            raise ConfigError("--ros2-bag", f"{out.parent} is not a folder", "a new folder in an existing one")
        return
    if force and (out / "metadata.yaml").is_file():
        if replace:
            shutil.rmtree(out)
        return
    raise ConfigError("--ros2-bag", f"{out} exists" + (" and is no bag folder" if force else ""),
                      "a new folder (rosbag2 writes the bag folder itself), or --force to replace an earlier bag")


def _write(out: Path, x: Export, topics: list[Topic]) -> Path:
    """Write the topics' messages in time order: at each row's stamp, first the sparse messages due by then
    (latched ones at the first row), then one message of each per-row topic."""
    rb = x.rb
    writer = rb.Writer(out, version=METADATA_VERSION, storage_plugin=rb.StoragePlugin.MCAP)
    writer.set_compression(rb.CompressionMode.STORAGE, rb.CompressionFormat.ZSTD)
    with writer:
        connections = {}
        for t in topics:
            qos = {"offered_qos_profiles": rb.LATCHED} if t.latched else {}
            connections[t.name] = writer.add_connection(t.name, t.msgtype, typestore=rb.ts, **qos)
        sparse = list(heapq.merge(*[[(ns, k, data) for ns, data in t.sparse] for k, t in enumerate(topics)],
                                  key=lambda m: (m[0], m[1])))
        per_row = [(connections[t.name], t.rows) for t in topics if t.rows is not None]
        write, s = writer.write, 0
        conns = [connections[t.name] for t in topics]
        for i, ns in enumerate(x.ns.tolist()):
            while s < len(sparse) and sparse[s][0] <= ns:
                write(conns[sparse[s][1]], sparse[s][0], sparse[s][2])
                s += 1
            for connection, rows in per_row:
                write(connection, ns, rows[i].tobytes())
        for ns, k, data in sparse[s:]:
            write(conns[k], ns, data)  # (after the last row: camera frames)
    return out / f"{out.name}.mcap"
