"""The studies of the book, one module per question; :mod:`sfdqn.reproduce` runs them all.

* :mod:`~sfdqn.experiments.store` -- the results folder: the dataset of Algorithm 1, its split and
  the training runs of Algorithm 2, each reused while its fingerprint holds (chapters 4-12).
* :mod:`~sfdqn.experiments.pool` -- the missing training runs in parallel processes, longest
  first (chapters 5-8).
* :mod:`~sfdqn.experiments.learning_curves` -- Fig. 7 with its spread over seeds, precision floors
  and ceilings (chapter 6, Sec. V-B).
* :mod:`~sfdqn.experiments.band_probe` -- can the network see the contact at all? (chapter 6).
* :mod:`~sfdqn.experiments.closed_loop` -- every controller on the test surfaces (chapter 7,
  Sec. V-C).
* :mod:`~sfdqn.experiments.speed_limit` -- the velocity upper bound of position actions
  (chapter 7, Sec. V-C).
* :mod:`~sfdqn.experiments.ablations` -- threshold, action step, networks, input scaling and
  offline alternatives (chapter 8).
* :mod:`~sfdqn.experiments.background` -- a stale background and tilted surfaces (chapter 8,
  Sec. V-D).
* :mod:`~sfdqn.experiments.tabular` -- fitted Q iteration over ContactRate bins: the objective
  and the data without the network (chapter 9).
* :mod:`~sfdqn.experiments.input_study` -- the network's input (raw frame, ``|I - B|`` or the
  mask) in simulation and on real frames; a standalone study the book shows when it has run
  (chapter 11).
* :mod:`~sfdqn.experiments.ceiling` -- the lookahead estimate: Q(s, a) of Eq. 2 by the simulator's
  own rollouts from D_test's exact states, and what its greedy policy scores (chapter 9).
* :mod:`~sfdqn.experiments.real_frames` -- the trained policies on real GelSight frames, a
  semi-real set and matched simulated states (chapter 12).
* :mod:`~sfdqn.experiments.sweep` -- grids of training runs from a TOML spec (chapter 10's map).
* :mod:`~sfdqn.experiments.realism` -- the simulated sensor against the real one (chapter 3).
* :mod:`~sfdqn.experiments.render_speed` -- how fast the simulated sensor renders (chapter 3).

Importing :mod:`sfdqn.experiments` itself is cheap: the modules load when imported.
"""
