"""Load models, one module each; crane_sim.model.registry lists them.

A load module holds, for its model: ``KIND`` (its enums.LoadModel member), ``state_layout``,
``initial_state`` (Python), and the compiled ``rope_end``, ``rhs``, ``outputs`` (and any
energy terms of its own); see docs/extending.md.
"""
