"""The fixed-target benchmark harness: runtimes to reward targets, ERT and runtime ECDFs, COCO's bbob.

* :mod:`~trainers.experiments.bench.problems`: the problems and their targets;
* :mod:`~trainers.experiments.bench.bbob`: COCO's ``bbob`` suite as problems, with COCO's observer;
* :mod:`~trainers.experiments.bench.config`: a benchmark config and its strategy line-up;
* :mod:`~trainers.experiments.bench.running`: one run, and all runs of a config on a worker pool;
* :mod:`~trainers.experiments.bench.records`: what is kept of each run, appended as runs finish;
* :mod:`~trainers.experiments.bench.statistics`: ERT, runtime quantiles, ECDFs (pure functions);
* :mod:`~trainers.experiments.bench.reports`: results.csv, ert.md, headline.md, ratios.md, ECDF figures;
* :mod:`~trainers.experiments.bench.command`: ``dreps-gym bench CONFIG``.
"""
