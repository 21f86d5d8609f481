"""Experiment tooling on top of the trainer: configs, comparisons, benchmarks, figures and replays.

Nothing but the command line (:mod:`trainers.cli`) imports this package. One module per job:

* :mod:`~trainers.experiments.config`: YAML experiment configs, checked key by key;
* :mod:`~trainers.experiments.jobs`: one (strategy, seed) run of a config;
* :mod:`~trainers.experiments.compare`: strategies × seeds in parallel, results written as runs finish;
* :mod:`~trainers.experiments.pools`: the worker pools that can end a hanging job (local or Ray);
* :mod:`~trainers.experiments.baselines`: SB3 agents and ARS on the same tasks and budgets;
* :mod:`~trainers.experiments.plotting`: learning-curve figures from ``curves.csv``;
* :mod:`~trainers.experiments.replay`: replay a saved model, write a GIF or PNG;
* :mod:`~trainers.experiments.bench`: the fixed-target benchmark harness (ERT, ECDF, COCO's bbob).
* :mod:`~trainers.experiments.commands`: the ``train``, ``compare``, ``plot`` and ``validate`` commands
  and the options they share (``replay``, ``evaluate``, ``tune`` and ``bench`` keep theirs in their module).
"""
