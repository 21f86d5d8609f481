"""The command line's commands that drive code living elsewhere in :mod:`trainers.experiments`.

One module per command (``train``, ``compare``, ``plot``, ``validate``), each with
``add_arguments(parser)`` and ``run(args) -> int`` and registered in ``trainers.cli.COMMANDS``; the
options and help texts several of them share are in :mod:`~trainers.experiments.commands.options`.
Like the command line, these modules import only the standard library at import time, so ``--help``
stays fast: the trainer and the experiment code are imported inside ``run``.
"""
