"""The thesis experiments (METHOD §6): protocol, parallel runs, sweeps, final table, outputs."""
from __future__ import annotations

from .protocol import (ALGORITHMS, BASELINES, IMPROVEMENT_VALUES, OCCUPANCY_VALUES,
                       TRAINING_SIZES, TREE_ALGORITHMS, Split, make_split, read_ids, task_seed,
                       write_ids)
from .runner import ExperimentData, Settings, Task, TaskResult, fit_predictor, prepare, run_tasks
from .driver import run_experiment
from .suites import (KINDS, ExperimentConfig, ExperimentOutput, final,
                     sweep_improvement, sweep_occupancy, training_size)

__all__ = ["ALGORITHMS", "BASELINES", "IMPROVEMENT_VALUES", "OCCUPANCY_VALUES", "TRAINING_SIZES",
           "TREE_ALGORITHMS", "Split", "make_split", "read_ids", "task_seed", "write_ids",
           "ExperimentData", "Settings", "Task", "TaskResult", "fit_predictor", "prepare",
           "run_tasks", "KINDS", "ExperimentConfig", "ExperimentOutput", "final",
           "run_experiment", "sweep_improvement", "sweep_occupancy", "training_size"]
