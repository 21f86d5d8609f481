# Sphere and separable ellipsoid (condition 1e6) at D = 100 and 300 from N(0, I), optimum at 1.5 x (1, ..., 1),
# 10 seeds, population 50 for everyone: the default DREPS (diagonal covariance model from D = 40), REPS with
# the improved fit, sep-CMA-ES (pycma CMA_diagonal) and, at D = 100, full pycma. Targets 1 % and 0.1 % of the
# initial mean's reward gap. Budgets 300 x D (D = 100), 200 x D (D = 300).
#   python -m dreps_gym bench configs/bench_highd.yaml --out docs/results/bench/highd --no-tensorboard
name: bench_highd
seeds: 10
strategies:
  dreps:         {strategy: dreps, n: 50, params: {}}
  reps-improved: {strategy: reps, n: 50, params: {variant: improved}}
  reps:          {strategy: reps, n: 50, params: {n_reuse: 200}}
  sepcma:        {strategy: cmaes, n: 50, params: {cma_options: {CMA_diagonal: true}}}
  cmaes:         {strategy: cmaes, n: 50, params: {}}
ratios:
  - {name: "DREPS / sep-CMA", strategy: [dreps], reference: [sepcma]}
  - {name: "REPS improved / sep-CMA", strategy: [reps-improved], reference: [sepcma]}
  - {name: "DREPS / paper REPS", strategy: [dreps], reference: [reps]}
table_targets: ["5%", "1%", "0.1%"]
problems:
  - {kind: function, function: sphere, dim: 100, init_mean: -1.5, budget: 30000, group: "sphere D=100"}
  - {kind: function, function: ellipsoid, dim: 100, init_mean: -1.5, budget: 30000, group: "ellipsoid D=100"}
  - {kind: function, function: sphere, dim: 300, init_mean: -1.5, budget: 60000, group: "sphere D=300",
     strategies: [dreps, reps-improved, reps, sepcma]}
  - {kind: function, function: ellipsoid, dim: 300, init_mean: -1.5, budget: 60000, group: "ellipsoid D=300",
     strategies: [dreps, reps-improved, reps, sepcma]}
