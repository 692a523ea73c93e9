"""The packed array layouts of a vehicle model and of its collision shapes, shared by the packers
(:mod:`uvms.model.vehicle`, :mod:`uvms.model.shapes`) and the kernels that read them (:mod:`uvms.dynamics.kernels`,
:mod:`uvms.geometry`).

A model is packed into ``body`` (one row per link), ``frames`` (one row per named frame), ``ints`` and the
current; these are the column offsets of a body row and the width of a frame row (R_parent_frame row-major, then
the offset p). Collision shapes are packed one row per placed shape, at the column offsets at the end.
"""

# column offsets of a body row: R and p of the tree (parent to child at zero angle), the joint axis, the 6×6
# inertia (rigid + added), the 6×6 linear damping, the strip drag of a cylinder (its length, the cross-flow gain;
# 0 for a general body), the per-DOF quadratic damping (6 gains d_k of −d_k |ν_k| ν_k in the body frame: a
# cylinder's surge and roll drag, a general body's Fossen terms), restoring
R_TREE, P_TREE, AXIS, INERTIA, DAMPING, STRIP_DRAG, QUADRATIC_DAMPING, RESTORING = 0, 9, 12, 15, 51, 87, 89, 95
BODY_WIDTH = 99
FRAME_WIDTH = 12

# ---------------------------------------------------------------------------------------------------------------
# collision shapes (:mod:`uvms.model.shapes` packs them, :mod:`uvms.geometry` reads them): one row per placed shape
# ---------------------------------------------------------------------------------------------------------------
# kind code; body index (−1: the world); radius (m) of a sphere about the shape frame's origin that holds the shape
# (inf for a plane); R_frame_shape row-major (9); p_frame_shape (3, m); the shape's parameters (m), by kind:
#   sphere (radius), capsule (radius, half length), box (three half extents),
#   plane (none), cone (seat radius, mouth radius, depth, wall thickness)
SHAPE_KIND, SHAPE_BODY, SHAPE_BOUND, SHAPE_R, SHAPE_P, SHAPE_PARAMS = 0, 1, 2, 3, 12, 15
SHAPE_N_PARAMS = 4
SHAPE_WIDTH = 19
KIND_SPHERE, KIND_CAPSULE, KIND_BOX, KIND_PLANE, KIND_CONE = 0, 1, 2, 3, 4
WORLD = -1  # SHAPE_BODY of a shape fixed in the world
