"""Runs: cases turned into models, loops, writers, result Datasets and figures (``base``);
one module per case kind (``bin``, ``couette``, ``couette_dem``)."""
from granflow.runs.base import (RunOptions, RunPlan, RunSpec, case_hash, checkpoint_meta, register_run, run_case,
                                run_spec, run_to_directory)

__all__ = ["RunOptions", "RunPlan", "RunSpec", "case_hash", "checkpoint_meta", "register_run", "run_case", "run_spec",
           "run_to_directory"]
