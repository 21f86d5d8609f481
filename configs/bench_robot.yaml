# The robot tasks at the budgets they are learnt with: the WAM circle (84 parameters, the paper's 50 rollouts
# x 30 updates, 10 seeds) and the bottles with the paper's 10 Gaussians per axis (20 parameters) and with 30
# (60 parameters), N = 20, 5,000 rollouts, 20 seeds. "dreps" is what a user gets (no options: at 60 and 84
# parameters the diagonal covariance model); "dreps-paper" the paper's algorithm; "reps" the paper's REPS
# (the baseline; on the circle with the paper's reuse of 200); pycma full and sep-CMA (CMA_diagonal) at the
# same population.
# Circle targets: cost of the policy mean at 0.75, 0.6, 0.5, 0.48 x the demonstration's; bottles: success
# (an S path knocking nothing) and 5 %, 1 %, 0.1 % of the range to the length bound.
#   python -m dreps_gym bench configs/bench_robot.yaml --out docs/results/bench/robot --no-tensorboard
name: bench_robot
seeds: 20
strategies:
  dreps:          {strategy: dreps, n: 20, params: {}}
  ndreps:         {strategy: ndreps, n: 20, params: {}}
  dreps-paper:    {strategy: dreps, n: 20, params: {variant: paper, n_reuse: 80}}
  reps:           {strategy: reps, n: 20, params: {n_reuse: 80}}
  cmaes:          {strategy: cmaes, n: 20, params: {}}
  sepcma:         {strategy: cmaes, n: 20, params: {cma_options: {CMA_diagonal: true}}}
  dreps-N50:      {strategy: dreps, n: 50, params: {}}
  ndreps-N50:     {strategy: ndreps, n: 50, params: {}}
  reps-improved-N50: {strategy: reps, n: 50, params: {variant: improved}}
  dreps-paper-N50: {strategy: dreps, n: 50, params: {variant: paper, n_reuse: 200}}
  reps-N50:       {strategy: reps, n: 50, params: {n_reuse: 200}}
  cmaes-N50:      {strategy: cmaes, n: 50, params: {}}
  sepcma-N50:     {strategy: cmaes, n: 50, params: {cma_options: {CMA_diagonal: true}}}
  random:         {strategy: random, n: 50, params: {}}
ratios:
  - {name: "DREPS / paper REPS", strategy: [dreps, dreps-N50], reference: [reps, reps-N50]}
  - {name: "DREPS / paper DREPS", strategy: [dreps, dreps-N50], reference: [dreps-paper, dreps-paper-N50]}
  - {name: "DREPS / best pycma", strategy: [dreps, dreps-N50], reference: [cmaes, sepcma, cmaes-N50, sepcma-N50]}
table_targets: ["success", "1%", "0.1%", "cost 0.75×demo", "cost 0.6×demo", "cost 0.5×demo"]
headline_targets: ["success", "1%", "cost 0.6×demo", "cost 0.5×demo"]
headline_groups: ["circle", "bottles 20", "bottles 60"]
problems:
  - {kind: circle, budget: 1500, group: "circle", seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9],
     strategies: [dreps-N50, ndreps-N50, reps-improved-N50, dreps-paper-N50, reps-N50, cmaes-N50, sepcma-N50, random]}
  - {kind: bottles, budget: 5000, group: "bottles 20", strategies: [dreps, ndreps, dreps-paper, reps, cmaes, sepcma]}
  - {kind: bottles, name: bottles60, budget: 5000, group: "bottles 60", kwargs: {n_basis: 30},
     strategies: [dreps, ndreps, dreps-paper, reps, cmaes, sepcma]}
