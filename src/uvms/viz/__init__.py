"""The paper's figures (Section VI, Figs. 3-7), a 3-D view and an animated replay of a docking run.

Every function returns a :class:`matplotlib.figure.Figure` built without pyplot, so importing or using
``uvms.viz`` never changes the caller's backend and never opens a window::

    from uvms.scenarios import load_scenario, run_docking
    from uvms import viz

    run = run_docking(load_scenario(overrides=["simulation.duration_s=45"])).run
    fig = viz.fig3_feature_error(run)          # or viz.fig3_feature_error(run.trajectory, ctx)
    fig.savefig("fig3.pdf")
    viz.write_figures(run, "out/")             # every figure as PNG + PDF, and animation.gif

    traj, ctx = viz.load_run_folder("out/")    # redraw from a run folder without simulating
"""

from uvms.viz.animation import animation_gif, write_animation
from uvms.viz.context import FigureContext, load_run_folder
from uvms.viz.export import FIGURES, figure_files, write_figures
from uvms.viz.figures import (
                              fig3_feature_error,
                              fig4_image_features,
                              fig5_obstacle,
                              fig6_actuators,
                              fig7_joint_angles,
)
from uvms.viz.scene import trajectory_3d

__all__ = [
    "FIGURES",
    "FigureContext",
    "animation_gif",
    "fig3_feature_error",
    "fig4_image_features",
    "fig5_obstacle",
    "fig6_actuators",
    "fig7_joint_angles",
    "figure_files",
    "load_run_folder",
    "trajectory_3d",
    "write_animation",
    "write_figures",
]
