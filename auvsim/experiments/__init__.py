"""Experiments: Table III, robustness and generic sweeps, run locally or on Dask, stored and reported."""

from auvsim.experiments.executors import DEFAULT_RUN_FN, SweepSummary, execute_run, run_sweep
from auvsim.experiments.grid import (
    LEVELS,
    PATHS,
    GridError,
    RunSpec,
    load_grid_file,
    robustness_cases,
    shape_std_for_slope,
    sweep_grid,
    table3_grid,
)
from auvsim.experiments.report import PAPER_TABLE3, build_report, cell_stats
from auvsim.experiments.store import ResultStore, atomic_write_json

__all__ = [
    "DEFAULT_RUN_FN",
    "LEVELS",
    "PAPER_TABLE3",
    "PATHS",
    "GridError",
    "ResultStore",
    "RunSpec",
    "SweepSummary",
    "atomic_write_json",
    "build_report",
    "cell_stats",
    "execute_run",
    "load_grid_file",
    "robustness_cases",
    "run_sweep",
    "shape_std_for_slope",
    "sweep_grid",
    "table3_grid",
]
