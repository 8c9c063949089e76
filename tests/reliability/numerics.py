"""Extreme but valid inputs: the run either solves them to tolerance or stops saying why."""

from reliability import Case, run_args

CASES = [
    Case("contrast-beyond-precision", "a block of viscosity 1e36 Pa s in a 1e21 Pa s mantle (contrast 1e15), no cut-off, 31 x 31 nodes",
         run_args("falling-block", "materials.block.viscosity=1e36", "domain.nx=31", "domain.ny=31"), 1,
         ["Stokes solve missed its tolerance", "contrast 1e+15", "physics.eta_min / physics.eta_max"]),
    Case("contrast-cut-off", "the same block with the cut-off `physics.eta_max = 1e27`",
         run_args("falling-block", "materials.block.viscosity=1e36", "physics.eta_max=1e27", "domain.nx=31",
                  "domain.ny=31"), 0,
         ["finished at step 1"]),
    Case("contrast-beyond-1-over-eps", "a block of viscosity 1e40 Pa s in a 1e21 Pa s mantle on 11 x 11 nodes, where "
         "every node touches the block and the solve itself looks clean", run_args("falling-block",
                                                                                    "materials.block.viscosity=1e40"),
         1, ["a ratio of 1e19", "beyond 1/eps = 4.5e+15", "physics.eta_min / physics.eta_max"]),
    Case("density-overflow", "`materials.block.density = 1e300` (the solve overflows)",
         run_args("falling-block", "materials.block.density=1e300"), 1,
         ["non-finite values (NaN or inf), an overflow", "the largest density is", "materials' density"]),
    Case("velocity-overflow", "a prescribed boundary velocity `vx = 1e300*x` (the right-hand side overflows)",
         run_args("falling-block", "boundary.velocity.top={kind='velocity', vx='1e300*x', vy=0}"), 2,
         ["the Stokes right-hand side overflows double precision", "boundary.velocity"]),
    Case("picard-not-converged", "a power-law mantle whose Picard iterations cannot reach `nonlinear.rtol = 1e-12` "
         "in `nonlinear.max_iterations = 2`",
         run_args("falling-block", 'materials.mantle.viscosity={law="dislocation_creep", n=3.0, E=0.0, A=1.25e-34}',
                  "physics.eta_min=1e19", "physics.eta_max=1e23", "nonlinear.max_iterations=2",
                  "nonlinear.rtol=1e-12"), 1,
         ["step 1: the Picard iterations did not converge", "residual history", "nonlinear.on_failure = 'continue'"]),
    Case("nonlinear-on-failure-unknown", "`nonlinear.on_failure = \"maybe\"`",
         run_args("falling-block", "nonlinear.on_failure=maybe"), 2,
         ["nonlinear.on_failure: unknown nonlinear on_failure 'maybe' (allowed: stop, continue)"]),
    Case("cut-offs-crossed", "`physics.eta_min = 1e24` above `physics.eta_max = 1e20`",
         run_args("falling-block", "physics.eta_min=1e24", "physics.eta_max=1e20"), 2,
         ["physics.eta_max: must be greater than physics.eta_min = 1e+24"]),
    Case("tolerance-zero", "`solver.tolerance = 0`", run_args("falling-block", "solver.tolerance=0"), 2,
         ["solver.tolerance: must be > 0, got 0.0"]),
    Case("at-rest", "a model at rest (block density equal to the mantle's): its round-off velocities are not "
         "motion; the step is the time left to the end time (or `time.max_dt`, or a cell's diffusion time)",
         run_args("falling-block", "materials.block.density=3200"), 0, ["finished at step 1, t = 20 Myr"]),
]
