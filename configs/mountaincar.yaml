# MountainCarContinuous-v0 (Gymnasium classic control) behind the episodic wrapper (envs/wrappers.py):
# one rollout = one episode (at most 999 steps) of the linear policy
# action = clip(W (obs - mu) / sigma + b), 2 observations x 1 action + 1 bias = 3 parameters, with ARS'
# running observation normalisation. Success = return of the policy mean >= 90 (the goal reached with
# little action cost; pycma reaches about 99 within 150 episodes).
#   python -m dreps_gym compare configs/mountaincar.yaml --with-sb3  # episodes and env steps to 90, best sample
name: mountaincar
description: "MountainCarContinuous-v0, linear policy (3 parameters), DREPS vs REPS vs CMA-ES vs ARS"
env: {id: dreps_gym/MountainCarContinuous-linear-v0, kwargs: {}}
n_rollouts: 10
updates: 15           # 150 episodes
init_std: 1.0         # initial policy N(0, I) over (W, b) in normalised-observation units
seeds: 10
threshold: 90.0
strategies:
  reps:   {epsilon: 0.5, n_reuse: 30}
  dreps:  {epsilon: 0.5, n_reuse: 30, xi: 5.0, chi: 1.0, n_low: 4, n_high: 1}
  cmaes:  {}          # pycma, population = n_rollouts, sigma0 from init_std
  random: {}
  ars:    {}          # sb3-contrib ARS on MountainCarContinuous-v0 itself: 5 directions = 10 episodes/update
