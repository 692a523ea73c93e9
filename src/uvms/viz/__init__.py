"""The paper's figures (Section VI, Figs. 3-7), a 3-D view, the replay page and an animated GIF of a docking run.

Every figure function returns a :class:`matplotlib.figure.Figure` built without pyplot, so importing or using
``uvms.viz`` never changes the caller's backend and never opens a window::

    from uvms.scenarios import load_scenario, run_docking
    from uvms import viz

    run = run_docking(load_scenario(overrides=["simulation.duration_s=45"])).run
    fig = viz.fig3_feature_error(run)          # or viz.fig3_feature_error(run.trajectory, ctx)
    fig.savefig("fig3.pdf")
    viz.write_figures(run, "out/")             # every figure as PNG (formats=("png", "pdf") adds PDFs)
    viz.write_replay(run, "out/replay.html")   # the replay page: open it in a browser

    traj, ctx = viz.load_run_folder("out/")    # redraw from a run folder without simulating

The names are loaded on first use, so ``uvms.viz.replay`` (which needs no matplotlib) stays cheap to import.
"""

import importlib

_LAZY = {
    "animation_gif": "animation", "write_animation": "animation",
    "FigureContext": "context", "load_run_folder": "context",
    "FIGURES": "export", "figure_files": "export", "write_figures": "export",
    "fig3_feature_error": "figures", "fig4_image_features": "figures", "fig5_obstacle": "figures",
    "fig6_actuators": "figures", "fig7_joint_angles": "figures",
    "REPLAY_NAME": "replay", "read_replay": "replay", "replay_html": "replay", "write_replay": "replay",
    "trajectory_3d": "scene",
}


def __getattr__(name):
    if name in _LAZY:
        return getattr(importlib.import_module(f"uvms.viz.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'uvms.viz' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))


__all__ = [  # noqa: RUF022 - grouped as in _LAZY
    "animation_gif", "write_animation", "FigureContext", "load_run_folder", "FIGURES", "figure_files",
    "write_figures", "fig3_feature_error", "fig4_image_features", "fig5_obstacle", "fig6_actuators",
    "fig7_joint_angles", "REPLAY_NAME", "read_replay", "replay_html", "write_replay", "trajectory_3d",
]
