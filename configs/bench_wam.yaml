# The paper's WAM tasks in the fixed-target harness, through their envs' evaluate_batch.
# Bottles (Sec. III-B, eq. 14, kinematic backend, bottles at 42 % / 58 % of the line as in
# configs/bottles.yaml): target "success" = the policy mean crosses between the bottles with none
# knocked (R > -1), and 5 %, 1 %, 0.1 % of the range from the initial mean's reward (-8.1) to the bound
# -0.105 (the straight line's length penalty, which no successful path reaches).
# Circle (Sec. III-C, 84 parameters): cost of the policy mean at 0.75, 0.6, 0.5, 0.48 x the
# demonstration's cost (theta = 0). Budgets: the paper's 50 x 100 rollouts (bottles), 50 x 30 (circle).
#   python -m dreps_gym bench configs/bench_wam.yaml --out docs/results/bench/wam --no-tensorboard
name: bench_wam
seeds: 20
budget_per_dim: 250
strategies: standard
problems:
  # A reduced line-up (a run costs ~0.5 s CPU, but the shared machine gave ~10 s wall per run):
  - {kind: bottles, budget: 5000, group: "WAM",
     strategies: [reps-N20, reps-N50, reps-N100, ndreps-N50, dreps-N20, dreps-N50, dreps-N100, dreps-paper-N50,
                  cmaes-default, cmaes-ipop, cmaes-N50, random]}
  - {kind: circle, budget: 1500, group: "WAM", seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9],
     strategies: [reps-N50, dreps-N50, dreps-paper-N50, cmaes-default, cmaes-ipop, cmaes-N50, random]}
