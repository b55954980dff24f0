"""The simulated world of chapter 3: youBot arm, surface and GelSight sensor.

* :mod:`sfdqn.sim.youbot` -- planar kinematics of joints 2-4 and the 9 joint actions (Sec. III-B).
* :mod:`sfdqn.sim.surface` -- seeded height profiles the mobile base travels along (Sec. V-C).
* :mod:`sfdqn.sim.gelsight` -- gel contact, elastic spread, the Taxim-style optical model and
  camera noise, with a fast ContactRate path for data collection.
* :mod:`sfdqn.sim.world` -- the combined simulator state, stepped by :mod:`sfdqn.env`.

Importing :mod:`sfdqn.sim` itself is cheap: the submodules load when imported.
"""
