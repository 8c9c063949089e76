"""Extreme but valid inputs: the run either solves them to tolerance or stops saying why."""

from reliability import Case, run_args

CASES = [
    Case("at-rest", "a model at rest (block density equal to the mantle's): its round-off velocities are not "
         "motion; the step is the time left to the end time (or `time.max_dt`, or a cell's diffusion time)",
         run_args("falling-block", "materials.block.density=3200"), 0, ["finished at step 1, t = 20 Myr"]),
]
