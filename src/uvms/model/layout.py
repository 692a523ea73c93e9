"""The packed array layout of a vehicle model, shared by the packer (:mod:`uvms.model.vehicle`) and the kernels
that read it (:mod:`uvms.dynamics.kernels`).

A model is packed into ``body`` (one row per link), ``frames`` (one row per named frame), ``ints`` and the
current; these are the column offsets of a body row and the width of a frame row (R_parent_frame row-major, then
the offset p).
"""

# column offsets of a body row: R and p of the tree (parent to child at zero angle), the joint axis, the 6×6
# inertia (rigid + added), the 6×6 linear damping, the drag (length, cross-flow, surge, roll gains), restoring
R_TREE, P_TREE, AXIS, INERTIA, DAMPING, DRAG, RESTORING = 0, 9, 12, 15, 51, 87, 91
BODY_WIDTH = 95
FRAME_WIDTH = 12
