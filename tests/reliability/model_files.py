"""Bad model files and bad ``--set`` values."""

from reliability import Case, run_args, run_case

DEEP_ARRAY = "a = " + "[" * 1000 + "]" * 1000 + "\n"
DEEP_TABLE = "a = " + "{b = " * 1000 + "1" + "}" * 1000 + "\n"
UTF16 = "[domain]\nnx = 11\n".encode("utf-16")
BINARY = bytes(range(128, 256)) * 4


def _deep_set(tmp):
    """The command line of the row (too long for the page)."""
    return run_case(Case("deep-set", "", run_args("falling-block", "domain.nx=" + "[" * 1000 + "]" * 1000)), tmp)


def _no_runtime_warning(tmp, output: str) -> None:
    assert "RuntimeWarning" not in output, output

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
    Case("deep-array", "a model file with an array nested 1000 deep (`a = [[[[...]]]]`)",
         ["run", "{tmp}/deep.toml", "--out", "{tmp}/out"], 2,
         ["model", "deep.toml", "nested too deeply to read"], files={"deep.toml": DEEP_ARRAY}),
    Case("deep-inline-table", "a model file with inline tables nested 1000 deep",
         ["run", "{tmp}/deep.toml", "--out", "{tmp}/out"], 2,
         ["model", "deep.toml", "nested too deeply to read"], files={"deep.toml": DEEP_TABLE}),
    Case("deep-set", "`fdmm run falling-block --set domain.nx=[[[[...]]]]`, the value nested 1000 deep",
         run=_deep_set, exit=2,
         words=["override 'domain.nx=[[[", "(2010 characters)", "nests arrays or tables too deeply"]),
    Case("model-folder", "a folder given as the model file", ["run", "{tmp}/models", "--out", "{tmp}/out"], 2,
         ["models: is a folder, not a model file"], files={"models/a.toml": ""}),
    Case("model-binary", "a binary file given as the model file", ["run", "{tmp}/model.toml", "--out", "{tmp}/out"], 2,
         ["model.toml: is not UTF-8 text (byte 0x80 at position 0)"], files={"model.toml": BINARY}),
    Case("model-utf16", "a model file saved as UTF-16", ["run", "{tmp}/model.toml", "--out", "{tmp}/out"], 2,
         ["model.toml: is UTF-16 text; TOML files are UTF-8"], files={"model.toml": UTF16}),
    Case("model-is-checkpoint", "a checkpoint given as the model file",
         ["run", "{tmp}/checkpoint_000002.npz", "--out", "{tmp}/out"], 2,
         ["is a checkpoint, not a model file: continue it with fdmm run --restart"],
         files={"checkpoint_000002.npz": b"PK\x03\x04" + bytes(60)}),
    Case("duplicate-key", "a key given twice in one table", ["run", "{tmp}/model.toml", "--out", "{tmp}/out"], 2,
         ["model.toml: TOML syntax error: Cannot overwrite a value (at line 3"],
         files={"model.toml": "[domain]\nnx = 11\nnx = 21\n"}),
    Case("elastic-without-time-step", "a shear modulus in a model without an elastic time step",
         run_args("falling-block", "materials.block.shear_modulus=1e10"), 2,
         ["elasticity.time_step", "materials.block.shear_modulus makes the model viscoelastic", "time.max_dt"]),
    Case("softening-without-strain", "a softened cohesion without the softening strain range",
         run_args("falling-block", "materials.block.plasticity={cohesion=1e7, cohesion_softened=1e6}"), 2,
         ["materials.block.plasticity.softening_strain", "need softening_strain = [e0, e1]"]),
    Case("plasticity-misspelt", "a misspelt plasticity key (`frictoin`)",
         run_args("falling-block", "materials.block.plasticity={cohesion=1e7, frictoin=30}"), 2,
         ["materials.block.plasticity.frictoin", "did you mean 'friction'", "allowed: cohesion, friction"]),
    Case("set-wrong-type", "`--set domain.nx=eleven`", run_args("falling-block", "domain.nx=eleven"), 2,
         ["domain.nx: must be an integer, got \"eleven\" (a string)"]),
    Case("grid-too-large", "a grid too large for memory (`domain.nx = 10000000`)",
         run_args("falling-block", "domain.nx=10000000", small=False), 2,
         ["domain.nx x domain.ny = 10000000 x 51 nodes", "needs at least", "TiB", "available"]),
    Case("markers-too-many", "a marker count too large for memory (`markers.per_cell = 100000000`, random layout)",
         run_args("falling-block", "markers.layout=random", "markers.per_cell=100000000", small=False), 2,
         ["250,000,000,000 markers", "markers.per_cell = 100000000", "needs at least", "available"]),
    Case("cell-too-large", "a domain 1e300 m wide (its cells' squares overflow)",
         run_args("falling-block", "domain.x1=1e300"), 2, ["domain.x1: the cell width", "outside [1e-100, 1e+100]"]),
    Case("viscosity-tiny", "`materials.block.viscosity = 1e-300` beside a 1e21 Pa s mantle",
         run_args("falling-block", "materials.block.viscosity=1e-300"), 1,
         ["1e-300 Pa s (materials.block.viscosity)", "1e+21 Pa s (materials.mantle.viscosity)", "ratio of 1e321",
          "1/eps", "physics.eta_min / physics.eta_max"], check=_no_runtime_warning),
    Case("velocity-nan-later", "a prescribed velocity that becomes NaN after the first step (`sqrt(1e13 - t)`)",
         run_args("falling-block", "boundary.velocity.top={kind='velocity', vx='sqrt(1e13 - t) * 1e-17', vy=0}",
                  steps=3), 2, ["boundary.velocity.top.vx", "is not finite at 21 of 21 points", "(t = "]),
    Case("output-field-unknown", "`output.fields` naming a field fdmm does not write (`vorticity`)",
         run_args("falling-block", 'output.fields=["phase", "vorticity"]'), 2,
         ["output.fields[1]: unknown output field 'vorticity'", "allowed: phase, rho, eta_s"]),
    Case("output-directory-absolute", "`output.directory` in a model file naming an absolute path",
         ["run", "falling-block", "--steps", "1", "--set", "output.directory=/tmp/elsewhere"], 2,
         ["output.directory", "relative"]),
]
