"""Bad model files and bad ``--set`` values."""

from reliability import Case, run_args

CASES = [
    Case("misspelt-keys", "three misspelt names in one file: `sph-cubc`, `h_factr`, `viscosty`",
         ["run", "{tmp}/typos.toml", "--out", "{tmp}/out"], 2,
         ["sph-cubc", "did you mean 'sph-cubic'", "h_factr", "viscosty", "did you mean 'viscosity'"],
         files={"typos.toml": '[domain]\nnx = 11\nny = 11\n[interpolator]\nname = "sph-cubc"\n'
                              'h_factr = 1.5\n[materials.rock]\nviscosty = 1e21\n'
                              'density = 3300\n[time]\nsteps = 1\n'}),
    Case("negative-viscosity", "a negative viscosity", run_args("falling-block", "materials.block.viscosity=-1"),
         2, ["materials.block.viscosity", "must be > 0 (Pa s), got -1.0"]),
    Case("temperature-expression-below-zero", "a fixed boundary temperature given as the expression `x*0 - 500`",
         run_args("falling-block-thermal", "boundary.temperature.top={kind='fixed', value='x*0 - 500'}"), 2,
         ["boundary.temperature.top", "-500"]),
    Case("layout-predicate-nan", "a layout predicate that is NaN in part of the domain (`sqrt(x - 250e3) > 100`)",
         run_args("falling-block", "layout=[{shape='expression', material='block', where='sqrt(x - 250e3) > 100'}]"),
         2, ["layout[0].where", "is not finite at", "first at (x, y)"]),
    Case("output-directory-absolute", "`output.directory` in a model file naming an absolute path",
         ["run", "falling-block", "--steps", "1", "--set", "output.directory=/tmp/elsewhere"], 2,
         ["output.directory", "relative"]),
]
