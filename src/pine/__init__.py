"""PINE: Physics-Informed Neural Estimator of ship hydrodynamic forces.

The library is organised one package per config group (see ``conf/``):
``pine.ship``, ``pine.simulator``, ``pine.data``, ``pine.ekf``, ``pine.model``,
``pine.search``, ``pine.voyage``, ``pine.deploy``; equations of motion live in
``pine.physics`` and evaluation metrics in ``pine.metrics``.
Units are SI throughout (m, s, kg, rad, N, N m).
"""

__version__ = "0.1.0"
