# The ablation of the improved DREPS in the fixed-target harness: each change of the improved DREPS switched on and off,
# at the N the README recommends (N = 20, reuse 4N), on the paper's tasks (eq. 12 in 2-D and N-D, the WAM
# bottles and circle) and COCO's bbob groups (f1-f24, D = 2, 5, 10, instances 1-5). The changes:
#   rate       the covariance moves toward the WMLE at CMA-ES's rank-mu rate of the weights' n_eff
#              (cov_rate "ess"; without it, "one": the paper's WMLE)
#   csa        the covariance's scale follows CMA-ES's cumulative step-size rule inside the KL bound
#              (step_size "csa"); rate + csa is variant "improved", neither is variant "paper"
#   repulsors  up to 4 low-reward clusters pushed away from (nDREPS has up to 3 and no attractor)
#   attractor  1 high-reward cluster pulled toward
#   ipop       IPOP restarts (restarts 9, incpopsize 2; opt-in)
# "reps" has none of them; "dreps+rate+csa" is the library's default DREPS. pycma (default population and
# IPOP) is the reference every change is measured against. Budgets and targets as in bench_paper.yaml,
# bench_wam.yaml and bench_bbob.yaml; ratios.md gives ERT ratios (improved DREPS / REPS, / pycma).
#   python -m dreps_gym bench configs/bench_ablation.yaml --out docs/results/bench/ablation --no-tensorboard
name: bench_ablation
seeds: 20
budget_per_dim: 1000
strategies:
  reps:                 {strategy: reps, n: 20, params: {n_reuse: 80}}
  reps+rate:            {strategy: reps, n: 20, params: {n_reuse: 80, cov_rate: ess}}
  reps+rate+csa:        {strategy: reps, n: 20, params: {n_reuse: 80, variant: improved}}
  attractor:            {strategy: dreps, n: 20, params: {n_reuse: 80, n_low: 0, variant: paper}}
  attractor+rate:       {strategy: dreps, n: 20, params: {n_reuse: 80, n_low: 0, step_size: none}}
  repulsors:            {strategy: ndreps, n: 20, params: {n_reuse: 80, variant: paper}}
  repulsors+rate:       {strategy: ndreps, n: 20, params: {n_reuse: 80, step_size: none}}
  repulsors+rate+csa:   {strategy: ndreps, n: 20, params: {n_reuse: 80}}
  dreps:                {strategy: dreps, n: 20, params: {n_reuse: 80, variant: paper}}
  dreps+csa:            {strategy: dreps, n: 20, params: {n_reuse: 80, cov_rate: one}}
  dreps+rate:           {strategy: dreps, n: 20, params: {n_reuse: 80, step_size: none}}
  dreps+rate+csa:       {strategy: dreps, n: 20, params: {n_reuse: 80}}
  dreps+rate+csa+ipop:  {strategy: dreps, n: 20, params: {n_reuse: 80, restarts: 9, incpopsize: 2}}
  cmaes-default:        {strategy: cmaes, n: default, params: {}}
  cmaes-ipop:           {strategy: cmaes, n: default, params: {restarts: 9, incpopsize: 2}}
ratios:
  - {name: "improved DREPS / REPS", strategy: [dreps+rate+csa], reference: [reps]}
  - {name: "improved DREPS / REPS with the same fit", strategy: [dreps+rate+csa], reference: [reps+rate+csa]}
  - {name: "improved DREPS / paper DREPS", strategy: [dreps+rate+csa], reference: [dreps]}
  - {name: "improved DREPS / pycma's best", strategy: [dreps+rate+csa], reference: [cmaes-default, cmaes-ipop]}
  - {name: "improved DREPS-IPOP / pycma's best", strategy: [dreps+rate+csa+ipop], reference: [cmaes-default, cmaes-ipop]}
merged_groups:  # each BBOB function group pooled over D = 2, 5, 10 (ERT / D), for the README's table
  "BBOB separable": ["separable D=2", "separable D=5", "separable D=10"]
  "BBOB moderate": ["moderate D=2", "moderate D=5", "moderate D=10"]
  "BBOB ill-conditioned": ["ill-conditioned D=2", "ill-conditioned D=5", "ill-conditioned D=10"]
  "BBOB multimodal": ["multimodal D=2", "multimodal D=5", "multimodal D=10"]
  "BBOB weakly structured": ["weakly structured D=2", "weakly structured D=5", "weakly structured D=10"]
table_targets: ["5%", "1%", "0.1%", "success", "cost 0.6×demo", "cost 0.5×demo"]
headline_targets: ["1%", "0.1%", "success", "cost 0.6×demo", "cost 0.5×demo"]
headline_groups: ["eq. 12, 2-D", "eq. 12, N-D", "bottles", "circle", "BBOB separable", "BBOB moderate",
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
  - {kind: circle, budget: 1500, group: "circle", seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]}
bbob: {functions: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24],
       dimensions: [2, 5, 10], instances: [1, 2, 3, 4, 5]}
