# Swimmer-v5 (MuJoCo, needs the mujoco extra) behind the episodic wrapper: linear policy on normalised
# observations (ARS V2 state normalisation), 8 observations x 2 actions + 2 biases = 18 parameters,
# 1,000 steps per episode. Success = return >= 325, the ARS paper's Swimmer threshold (Mania, Guy & Recht
# 2018, Table 1). ARS runs with that paper's Swimmer settings (N = 1 direction, b = 1, step 0.02, noise
# 0.01: 2 episodes per update) on Swimmer-v5 itself; everyone gets the same 400-episode budget and seeds.
# Measured (5 seeds, see the README): episodes until the policy mean first reaches 325, median: CMA-ES 220,
# REPS 280, DREPS 380 (4/5 runs each); ARS V2 reached it in 1/5 runs within 400 episodes.
#   python -m dreps_gym compare configs/swimmer.yaml --with-sb3      # ARS is an SB3 agent: opt-in
name: swimmer
description: "Swimmer-v5, linear policy (18 parameters), DREPS vs CMA-ES vs ARS, threshold 325"
env: {id: dreps_gym/Swimmer-linear-v0, kwargs: {}}
n_rollouts: 20
updates: 20           # 400 episodes = 400,000 env steps
init_std: 1.0         # initial policy N(0, I) over (W, b) in normalised-observation units
seeds: 5
threshold: 325.0
strategies:
  dreps:  {epsilon: 0.5, n_reuse: 60, xi: 5.0, chi: 1.0, n_low: 4, n_high: 1}
  reps:   {epsilon: 0.5, n_reuse: 60}
  cmaes:  {}          # pycma, population = n_rollouts = 20, sigma0 from init_std
  # ARS V2 (normalised observations, like our linear policy) with the paper's Swimmer step sizes; the paper
  # and rl-baselines3-zoo use V1 on Swimmer: normalize_observations: false (not measured here, see README)
  ars:    {n_delta: 1, n_top: 1, learning_rate: 0.02, delta_std: 0.01}
