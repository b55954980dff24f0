"""sfdqn: an executable companion to a GelSight surface-following paper.

The paper: *Surface Following using Deep Reinforcement Learning and a GelSight Tactile Sensor*
(Lu, Wang, Luo).

Importing the package is cheap and has no side effects: heavy parts (torch, the simulator,
plotting) load only when their module is imported.
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
