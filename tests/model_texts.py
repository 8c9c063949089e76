"""Model-file texts shared by the schema and configuration tests."""

#: The smallest complete model: a box, one material, three steps.
MANTLE_ONLY = """
[domain]
x1 = 1000.0
y1 = 500.0
nx = 11
ny = 6

[materials.mantle]
density = 3300
viscosity = 1e21

[time]
steps = 3
"""


def nondimensional_box(nodes: int, lo: float = 0.0, hi: float = 1.0) -> str:
    """The ``[domain]``, ``[units]`` and ``[physics]`` tables of a square nondimensional box without gravity
    or energy equation, ``lo <= x, y <= hi`` on ``nodes`` x ``nodes`` nodes (the rheology tests' models)."""
    return f"""
[domain]
x0 = {lo}
x1 = {hi}
y0 = {lo}
y1 = {hi}
nx = {nodes}
ny = {nodes}
[units]
system = "nondimensional"
[physics]
gravity = [0.0, 0.0]
energy = false
"""
