"""The subcommands of ``sfdqn`` (:mod:`sfdqn.cli`): their flags, their errors, their bodies.

:mod:`~sfdqn.commands.flags` generates each subcommand's flags from the configs with tyro,
:mod:`~sfdqn.commands.errors` makes every error one line, :mod:`~sfdqn.commands.options` holds
what the subcommands share (the flag aliases, the store, the dataset's name),
:mod:`~sfdqn.commands.runs` runs one stage (``collect``, ``train``, ``evaluate``) and
:mod:`~sfdqn.commands.studies` the studies beside ``reproduce`` (``sweep``, ``input-study``,
``map-closed-loop``). ``reproduce`` itself, the top-level parser and ``main`` are in
:mod:`sfdqn.cli`, the one module that reads the orchestrator.
"""
