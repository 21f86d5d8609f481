# HalfCheetah-v5 (MuJoCo, needs the mujoco extra) behind the episodic wrapper: linear policy on
# normalised observations, 17 observations x 6 actions + 6 biases = 108 parameters, 1,000 steps per
# episode. ARS settings are the ARS paper's for HalfCheetah (N = 32 directions, b = 4 best, step 0.02,
# noise 0.03). Configured, not benchmarked in the README (budget too large for 2 cores).
#   python -m dreps_gym compare configs/halfcheetah.yaml --quick
name: halfcheetah
description: "HalfCheetah-v5, linear policy (108 parameters), DREPS vs CMA-ES vs ARS"
env: {id: dreps_gym/HalfCheetah-linear-v0, kwargs: {}}
n_rollouts: 64
updates: 50
init_std: 0.1
seeds: 5
threshold: 3430.0     # the ARS paper's HalfCheetah threshold
strategies:
  dreps:  {epsilon: 0.5, n_reuse: 192, xi: 5.0, chi: 1.0, n_low: 4, n_high: 1}
  cmaes:  {}
  ars:    {n_delta: 32, n_top: 4, learning_rate: 0.02, delta_std: 0.03}
