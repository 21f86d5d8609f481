# COCO's bbob-largescale suite (cocoex): f1-f24 at D = 40 and 80 (160 did not fit the shared 2-core machine's time), instances 3 and 4 (instances 1-2 of nine
# functions were the development proxy), budget 500 x D evaluations, start at COCO's initial solution with sigma0 = 2. Pooled by function group and D.
# "dreps" is what a user gets (N = 20, reuse 4N; the diagonal covariance model at these D); "reps" the
# paper's REPS at the same N and reuse; pycma full and with CMA_diagonal (sep-CMA-ES), both at pycma's
# default population 4 + floor(3 ln D) (15 and 17) and at the same population 20.
#   python -m dreps_gym bench configs/bench_largescale.yaml --out docs/results/bench/largescale --no-tensorboard
name: bench_largescale
budget_per_dim: 500
strategies:
  dreps:          {strategy: dreps, n: 20, params: {}}
  reps:           {strategy: reps, n: 20, params: {n_reuse: 80}}
  cmaes-default:  {strategy: cmaes, n: default, params: {}}
  sepcma-default: {strategy: cmaes, n: default, params: {cma_options: {CMA_diagonal: true}}}
  cmaes-N20:      {strategy: cmaes, n: 20, params: {}}
  sepcma-N20:     {strategy: cmaes, n: 20, params: {cma_options: {CMA_diagonal: true}}}
ratios:
  - {name: "DREPS / REPS", strategy: [dreps], reference: [reps]}
  - {name: "DREPS / best pycma", strategy: [dreps], reference: [cmaes-default, sepcma-default, cmaes-N20, sepcma-N20]}
  - {name: "DREPS / best pycma at N = 20", strategy: [dreps], reference: [cmaes-N20, sepcma-N20]}
merged_groups:
  "separable": ["largescale separable D=40", "largescale separable D=80"]
  "moderate": ["largescale moderate D=40", "largescale moderate D=80"]
  "ill-conditioned": ["largescale ill-conditioned D=40", "largescale ill-conditioned D=80"]
  "multimodal": ["largescale multimodal D=40", "largescale multimodal D=80"]
  "weakly structured": ["largescale weakly structured D=40", "largescale weakly structured D=80"]
table_targets: ["Δf 1e+1", "Δf 1e+0", "Δf 1e-2", "5%", "1%", "0.1%"]
headline_targets: ["1%", "0.1%", "Δf 1e+0"]
headline_groups: ["separable", "moderate", "ill-conditioned", "multimodal", "weakly structured"]
ecdf_targets: ["Δf 1e+1", "Δf 1e+0", "Δf 1e-1", "Δf 1e-2", "Δf 1e-3", "Δf 1e-4", "Δf 1e-5", "Δf 1e-6",
               "Δf 1e-7", "Δf 1e-8"]
bbob: {suite: bbob-largescale, functions: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19,
                                           20, 21, 22, 23, 24], dimensions: [40, 80], instances: [3, 4]}
