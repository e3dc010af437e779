"""Default values of the model's settings, shared by the Python API and the command line.

Plain Python (no numpy), so the CLI can show them in ``--help`` without importing the solver.
"""

#: Lateral cone stiffness fixed in the paper by matching the FE rebound (Fig. S10a), N/m.
DEFAULT_CONE_STIFFNESS = 2.0e3
#: Vertical contact damping of Table S1, N·s/m (20 µN·s/m).
DEFAULT_NORMAL_DAMPING = 20e-6
#: Default search windows in x/L (issue #2): displacement near the tip, slope over the body.
DISPLACEMENT_WINDOW = (0.8, 1.0)
SLOPE_WINDOW = (0.05, 0.9)
#: Default quasistatic frequency for the electrostatic blind spots (Methods), Hz.
QUASISTATIC_HZ = 30e3
#: What a detector reads (``--detection``): displacement (interferometer) or slope, shown as an
#: apparent displacement (optical beam deflection).
DETECTIONS = ("displacement", "slope")
