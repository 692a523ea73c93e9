"""Monte Carlo sweeps of the docking scenario (Dask ``LocalCluster`` by default, or a cluster by address)."""

from uvms.batch.cluster import ClusterError
from uvms.batch.sweep import (
    RunTask,
    SweepInterrupted,
    SweepPlan,
    SweepResult,
    SweepSpec,
    execute_run,
    plan_sweep,
    run_sweep,
)
from uvms.batch.vary import Variation, parse_variation

__all__ = ["ClusterError", "RunTask", "SweepInterrupted", "SweepPlan", "SweepResult", "SweepSpec", "Variation",
           "execute_run", "parse_variation", "plan_sweep", "run_sweep"]
