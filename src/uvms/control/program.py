"""A hierarchy as the compiled controllers take it: named records of the tasks, their gains and references.

Each level of a hierarchy is one task, encoded as (kind, argument) (:meth:`~uvms.control.tasks.base.Task.
compiled` gives a task's encoding):

* ``FRAME`` — the 6-D body Jacobian of frame ``argument`` (the camera task);
* ``JOINTS`` — the joints ``joint_list[argument : argument + m]`` (the joint task, or one joint);
* ``SPHERE`` — the distance of the base origin to the point ``floats[argument : argument + 3]``;
* ``HULL`` — the hull's smooth-minimum distance to one body, encoded at ``floats[argument:]``
  (:class:`~uvms.control.tasks.hull.HullDistanceTask`);
* ``PROJECTED`` — a frame task without some directions of its value space: ``floats[argument:]`` = [frame, m',
  the m' × 6 orthonormal rows P], so that J' = P J (a level that yields a direction to a set task);
* ``ROLL_PITCH`` — the roll and pitch of the base (ZYX Euler angles; the vehicle's attitude task);
* ``EXTERNAL`` — rows evaluated in Python (a task of the user's without a compiled form), at rows
  ``argument …`` of :data:`ExternalRows`.

A program carries what numba should compile for it: ``hull`` and ``external`` are None when no level is of that
kind, and the code of those kinds is then left out of the compiled controller.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from uvms.errors import ConfigError
from uvms.records import record

FRAME, JOINTS, SPHERE, HULL, PROJECTED, ROLL_PITCH, EXTERNAL = range(7)
HAS = np.array([True])[0]  # the marker of a kind present (a value, not a literal: see uvms.geometry.contact.TRUE)

TaskProgram = record("TaskProgram", "kinds args joint_list floats offsets K D fd_step exact sigma_bound hull external",
                     """A hierarchy of r levels: the task kind and argument of each level (module docstring), the
joint list and the tasks' floats, the level offsets in the stacked task vectors (r + 1), the block-diagonal
stiffness K and damping D (nv × nv), the central-difference step h‖ζ‖ of §4a, whether J̄̇ is exact (else the
difference), the bound on σ_min below which a level is singular, the marker of HULL levels (None: none) and the
:data:`ExternalRows` of EXTERNAL levels (None: none).""")

References = record("References", "x_des pose_des has_position xd xdd", """Task references in a program's layout:
the stacked position references x^d (FRAME and PROJECTED levels use ``pose_des``), the 4 × 4 desired pose of each
level, whether a level has a position reference, and the stacked ẋ^d and ẍ^d.""")

ExternalRows = record("ExternalRows", "rows rows_plus rows_minus jdz values errors", """The rows of the tasks that
are evaluated in Python, at q: their Jacobian rows J (n × nv), the same at q ⊕ ±hζ (h‖ζ‖ = the program's
``fd_step``: for the difference of J̄̇ and Ȧ), J̇ζ, the values x and the errors x̃ = x − x^d (n each).""")


def level_offsets(dims: Sequence[int]) -> np.ndarray:
    """[0, m_1, m_1 + m_2, …]: where each level starts in the stacked task vectors."""
    return np.concatenate([[0], np.cumsum(dims)]).astype(np.int64)


def encode_tasks(model, tasks) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[int]] | None:
    """(kinds, args, joint list, floats, the levels that are EXTERNAL) of tasks in order; a task without a
    compiled form becomes EXTERNAL (its rows come from Python), with its rows numbered in order."""
    kinds, args, joint_list, floats, external = [], [], [], [], []
    n_external_rows = 0
    for i, task in enumerate(tasks):
        spec = task.compiled(model)
        if spec is None:
            kinds.append(EXTERNAL)
            args.append(n_external_rows)
            n_external_rows += task.dim
            external.append(i)
            continue
        kind, ints, fl = spec
        kinds.append(kind)
        if kind == JOINTS:
            args.append(len(joint_list))
            joint_list.extend(ints)
        elif kind in (SPHERE, HULL, PROJECTED):
            args.append(len(floats))
            floats.extend(fl)
        elif kind in (FRAME, ROLL_PITCH):
            args.append(ints[0] if ints else 0)
        else:
            raise ConfigError("task", f"unknown compiled kind {kind}", "one of the kinds of uvms.control.program")
    as_int = lambda x: np.asarray(x, dtype=np.int64)  # noqa: E731
    return (as_int(kinds), as_int(args), as_int(joint_list + [0]), np.asarray(floats + [0.0], dtype=float),
            external)


def encode_references(names: Sequence[str], kinds: np.ndarray, offsets: np.ndarray, references) -> References:
    """The :data:`References` of a mapping of task names (``references``; None: none) for the levels ``names`` of
    the given kinds: each level's ẋ^d, ẍ^d and x^d (its 4 × 4 pose for FRAME and PROJECTED levels)."""
    n, r = int(offsets[-1]), len(names)
    x_des, xd, xdd = np.zeros(n), np.zeros(n), np.zeros(n)
    pose_des = np.zeros((max(r, 1), 4, 4))
    has_position = np.zeros(max(r, 1), dtype=np.int64)
    for i, name in enumerate(names):
        ref = references.get(name) if references else None
        if ref is None:
            continue
        a, b = int(offsets[i]), int(offsets[i + 1])
        if ref.velocity is not None:
            xd[a:b] = ref.velocity
        if ref.acceleration is not None:
            xdd[a:b] = ref.acceleration
        if ref.position is not None:
            has_position[i] = 1
            if kinds[i] in (FRAME, PROJECTED):
                pose_des[i] = ref.position
            elif kinds[i] != EXTERNAL:
                x_des[a:b] = ref.position
    return References(x_des, pose_des, has_position, xd, xdd)


def block_diagonal(blocks: Sequence[np.ndarray], offsets: np.ndarray) -> np.ndarray:
    """blkdiag of the level blocks at the offsets."""
    n = int(offsets[-1])
    out = np.zeros((n, n))
    for i, G in enumerate(blocks):
        a, b = int(offsets[i]), int(offsets[i + 1])
        out[a:b, a:b] = G
    return out
