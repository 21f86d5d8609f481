# The default at D <= 20 against the previous default (the improved DREPS before the diagonal model, the
# fresh-batch step-size path, the clusters' noise margin and reuse 4N), on held-out seeds and instances:
# eq. 12 in 2-D and N-D (D = 5, 10, 20, K = 3, 5) and the WAM bottles (seeds 20-39), COCO's bbob f1-f24 at
# D = 2, 5, 10, 20 (instances 6-10). N = 20 for the REPS family. The "-previous" rows were measured with the
# code of commit fa83d16 (the previous default; `n_reuse: 80` was its reuse at N = 20) by running this config
# with only those two strategies into the same output folder; then this config was resumed with the current
# code (--resume keeps the rows already there). On the current code the "-previous" rows are the default
# with reuse 80, so a fresh run of this config alone compares reuse 80 with 4N, not the two defaults:
#   git worktree add ../previous fa83d16 && (cd ../previous && python -m dreps_gym bench PREVIOUS.yaml --out OUT)
#   python -m dreps_gym bench configs/bench_regression.yaml --out OUT --resume --no-tensorboard
name: bench_regression
seeds: [20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39]
budget_per_dim: 1000
strategies:
  dreps:           {strategy: dreps, n: 20, params: {}}
  ndreps:          {strategy: ndreps, n: 20, params: {}}
  dreps-previous:  {strategy: dreps, n: 20, params: {n_reuse: 80}}
  ndreps-previous: {strategy: ndreps, n: 20, params: {n_reuse: 80}}
  reps:            {strategy: reps, n: 20, params: {n_reuse: 80}}
  cmaes-default:   {strategy: cmaes, n: default, params: {}}
ratios:
  - {name: "DREPS / previous DREPS", strategy: [dreps], reference: [dreps-previous]}
  - {name: "nDREPS / previous nDREPS", strategy: [ndreps], reference: [ndreps-previous]}
  - {name: "DREPS / REPS", strategy: [dreps], reference: [reps]}
  - {name: "DREPS / pycma", strategy: [dreps], reference: [cmaes-default]}
merged_groups:
  "BBOB separable": ["separable D=2", "separable D=5", "separable D=10", "separable D=20"]
  "BBOB moderate": ["moderate D=2", "moderate D=5", "moderate D=10", "moderate D=20"]
  "BBOB ill-conditioned": ["ill-conditioned D=2", "ill-conditioned D=5", "ill-conditioned D=10", "ill-conditioned D=20"]
  "BBOB multimodal": ["multimodal D=2", "multimodal D=5", "multimodal D=10", "multimodal D=20"]
  "BBOB weakly structured": ["weakly structured D=2", "weakly structured D=5", "weakly structured D=10", "weakly structured D=20"]
table_targets: ["5%", "1%", "0.1%", "success"]
headline_targets: ["1%", "0.1%", "success"]
headline_groups: ["eq. 12, 2-D", "eq. 12, N-D", "bottles", "BBOB separable", "BBOB moderate",
                  "BBOB ill-conditioned", "BBOB multimodal", "BBOB weakly structured"]
problems:
  - {kind: multimodal, dim: 2, n_optima: 3, group: "eq. 12, 2-D"}
  - {kind: multimodal, dim: 5, n_optima: 3, budget_per_dim: 500, group: "eq. 12, N-D"}
  - {kind: multimodal, dim: 5, n_optima: 5, budget_per_dim: 500, group: "eq. 12, N-D"}
  - {kind: multimodal, dim: 10, n_optima: 3, budget_per_dim: 500, group: "eq. 12, N-D"}
  - {kind: multimodal, dim: 10, n_optima: 5, budget_per_dim: 500, group: "eq. 12, N-D"}
  - {kind: multimodal, dim: 20, n_optima: 3, budget_per_dim: 500, group: "eq. 12, N-D"}
  - {kind: multimodal, dim: 20, n_optima: 5, budget_per_dim: 500, group: "eq. 12, N-D"}
  - {kind: bottles, budget: 5000, group: "bottles"}
bbob: {functions: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24],
       dimensions: [2, 5, 10, 20], instances: [6, 7, 8, 9, 10]}
