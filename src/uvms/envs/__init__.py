"""Gymnasium environments over the scenarios (the optional extra ``uvms[rl]``).

Importing this package registers ``uvms/Docking-v0`` (:class:`~uvms.envs.scenario.DockingEnv`) and
``uvms/Intervention-v0`` (:class:`~uvms.envs.intervention.InterventionEnv`), so ``gymnasium.make("uvms/Docking-v0")``
works. Every environment steps the scenario's own closed loop
(:class:`uvms.sim.engine.Simulation`, compiled where it can be): an environment adds no loop of its own, only
what the agent sees, does and is rewarded for.
"""

try:
    import gymnasium
except ImportError as exc:  # pragma: no cover - the extra is missing
    raise ImportError("uvms.envs needs gymnasium: pip install 'uvms[rl]'") from exc

from uvms.envs.intervention import InterventionEnv
from uvms.envs.scenario import DockingEnv, ScenarioEnv

for _id, _entry in (("uvms/Docking-v0", "uvms.envs.scenario:DockingEnv"),
                    ("uvms/Intervention-v0", "uvms.envs.intervention:InterventionEnv")):
    if _id not in gymnasium.registry:
        gymnasium.register(id=_id, entry_point=_entry)

__all__ = ["DockingEnv", "InterventionEnv", "ScenarioEnv"]
