# Hopper-v5 (MuJoCo, needs the mujoco extra) behind the episodic wrapper: linear policy on normalised
# observations, 11 observations x 3 actions + 3 biases = 36 parameters; episodes end when the hopper
# falls (at most 1,000 steps). ARS settings are the ARS paper's for Hopper (N = 8 directions, b = 4 best,
# step 0.01, noise 0.025). Every method trains on the same unshaped reward (the ARS paper and
# rl-baselines3-zoo remove ARS' survival bonus during training; that would be shaping for one method
# alone). Configured, not benchmarked in the README (budget too large for 2 cores).
#   python -m dreps_gym compare configs/hopper.yaml --quick
name: hopper
description: "Hopper-v5, linear policy (36 parameters), DREPS vs CMA-ES vs ARS"
env: {id: dreps_gym/Hopper-linear-v0, kwargs: {}}
n_rollouts: 16
updates: 100
init_std: 0.1
seeds: 5
threshold: 3120.0     # the ARS paper's Hopper threshold
strategies:
  dreps:  {epsilon: 0.5, n_reuse: 48, xi: 5.0, chi: 1.0, n_low: 4, n_high: 1}
  cmaes:  {}
  ars:    {n_delta: 8, n_top: 4, learning_rate: 0.01, delta_std: 0.025}
