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
