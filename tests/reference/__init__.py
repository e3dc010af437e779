"""Independent reference solvers for the nullspot test suite.

These modules deliberately do NOT import ``nullspot``; they re-derive the
Euler-Bernoulli contact-resonance beam (Bradler et al. / Checa et al., Suppl.
Note 1) from the physics and solve it two independent ways:

* :mod:`.hermite_fe`   - cubic Hermite finite elements + Richardson extrapolation
* :mod:`.bvp_reference` - collocation (``scipy.integrate.solve_bvp``) of the
  strong-form two-segment boundary value problem.

:mod:`.beam_spec` holds the inputs and the contact algebra (S2, S6-S9, S14-S17).
"""
from .beam_spec import BeamSpec, EPS0, BETA1_FREE, multi75_spec  # noqa: F401
