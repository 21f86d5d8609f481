# Issue 12's ablation in the fixed-target harness: each change of the improved DREPS switched on and off,
# at the N the README recommends (N = 20, reuse 4N), on the paper's tasks (eq. 12 in 2-D and N-D, the WAM
# bottles and circle) and COCO's bbob groups (f1-f24, D = 2, 5, 10, instances 1-5). The changes:
#   rate       the covariance moves toward the WMLE at CMA-ES's rank-mu rate of the weights' n_eff
#              (variant "improved"; without it, variant "paper": the paper's WMLE)
#   repulsors  up to 4 low-reward clusters pushed away from (nDREPS has up to 3 and no attractor)
#   attractor  1 high-reward cluster pulled toward
# "reps" has none of them; "dreps+rate" is the library's default DREPS. pycma (default population and
# IPOP) is the reference the issue measures against. Budgets and targets as in bench_paper.yaml,
# bench_wam.yaml and bench_bbob.yaml; ratios.md gives ERT ratios (improved DREPS / REPS, / pycma).
#   python -m dreps_gym bench configs/bench_ablation.yaml --out docs/results/bench/ablation --no-tensorboard
name: bench_ablation
seeds: 20
budget_per_dim: 1000
strategies:
  reps:                 {strategy: reps, n: 20, params: {n_reuse: 80}}
  reps+rate:            {strategy: reps, n: 20, params: {n_reuse: 80, variant: improved}}
  attractor:            {strategy: dreps, n: 20, params: {n_reuse: 80, n_low: 0, variant: paper}}
  attractor+rate:       {strategy: dreps, n: 20, params: {n_reuse: 80, n_low: 0}}
  repulsors:            {strategy: ndreps, n: 20, params: {n_reuse: 80, variant: paper}}
  repulsors+rate:       {strategy: ndreps, n: 20, params: {n_reuse: 80}}
  dreps:                {strategy: dreps, n: 20, params: {n_reuse: 80, variant: paper}}
  dreps+rate:           {strategy: dreps, n: 20, params: {n_reuse: 80}}
  cmaes-default:        {strategy: cmaes, n: default, params: {}}
  cmaes-ipop:           {strategy: cmaes, n: default, params: {restarts: 9, incpopsize: 2}}
ratios:
  - {name: "improved DREPS / REPS", strategy: [dreps+rate], reference: [reps]}
  - {name: "improved DREPS / paper DREPS", strategy: [dreps+rate], reference: [dreps]}
  - {name: "improved DREPS / pycma's best", strategy: [dreps+rate], reference: [cmaes-default, cmaes-ipop]}
table_targets: ["5%", "1%", "0.1%", "success", "cost 0.6×demo", "cost 0.5×demo"]
headline_targets: ["1%", "0.1%"]
problems:
  - {kind: multimodal, dim: 2, n_optima: 3, group: "eq. 12, 2-D"}
  - {kind: multimodal, dim: 5, n_optima: 3, budget_per_dim: 500, group: "eq. 12, N-D"}
  - {kind: multimodal, dim: 5, n_optima: 5, budget_per_dim: 500, group: "eq. 12, N-D"}
  - {kind: multimodal, dim: 10, n_optima: 3, budget_per_dim: 500, group: "eq. 12, N-D"}
  - {kind: multimodal, dim: 10, n_optima: 5, budget_per_dim: 500, group: "eq. 12, N-D"}
  - {kind: multimodal, dim: 20, n_optima: 3, budget_per_dim: 500, group: "eq. 12, N-D"}
  - {kind: multimodal, dim: 20, n_optima: 5, budget_per_dim: 500, group: "eq. 12, N-D"}
  - {kind: bottles, budget: 5000, group: "bottles"}
  - {kind: circle, budget: 1500, group: "circle", seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]}
bbob: {functions: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24],
       dimensions: [2, 5, 10], instances: [1, 2, 3, 4, 5]}
