# Fixed-target benchmark of the paper's multi-modal task (Colomé & Torras 2017, eq. 12) and its N-D
# generalisation (the scalability study: D = 5, 10, 20 with K = 3 and 5 optima on a circle of radius 1.5
# in the first two coordinates). Initial policy N(0, I) for every strategy, the same 20 seeds.
# Targets: 5 %, 1 %, 0.1 %, 0.01 % of the range between the reward of the initial mean and the optimum
# (found numerically: with K = 5 the maxima of eq. 12 lie inside the pentagon of the psi_i).
# Strategies: REPS / nDREPS / DREPS at N = 10, 20, 50, 100 with reuse 4N; pycma with its default
# population (4 + floor(3 ln D)) and with population N; pycma IPOP (when the cmaes strategy has
# restarts); random search.
#   python -m dreps_gym bench configs/bench_paper.yaml --out docs/results/bench/paper --no-tensorboard
name: bench_paper
seeds: 20
budget_per_dim: 500          # rollouts per dimension: 1000 for the 2-D task (below), 2500-10000 in N-D
strategies: standard
problems:
  - {kind: multimodal, dim: 2, n_optima: 3, budget_per_dim: 1000, group: "2-D"}
  - {kind: multimodal, dim: 5, n_optima: 3, group: "N-D"}
  - {kind: multimodal, dim: 5, n_optima: 5, group: "N-D"}
  - {kind: multimodal, dim: 10, n_optima: 3, group: "N-D"}
  - {kind: multimodal, dim: 10, n_optima: 5, group: "N-D"}
  - {kind: multimodal, dim: 20, n_optima: 3, group: "N-D"}
  - {kind: multimodal, dim: 20, n_optima: 5, group: "N-D"}
