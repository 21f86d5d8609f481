# The paper's 2-D multi-modal task (Colomé & Torras 2017, Sec. IV-A, eq. 12): three optima on a
# triangle of radius 1.5, reward ≈ -10.98 at each. N = 100 rollouts per update, up to 400 reused,
# initial policy N(0, I), epsilon = 0.5, xi = 5, chi = 2 epsilon.
#   python -m dreps_gym train configs/multimodal2d.yaml --strategy dreps --seed 0
#   python -m dreps_gym compare configs/multimodal2d.yaml --seeds 50   # REPS family, CMA-ES, random; its wall
#       and CPU time: docs/results/compare/multimodal2d/headline.md. --with-sb3 adds PPO, SAC, TD3, A2C (slow)
name: multimodal2d
description: "Paper Sec. IV-A: 2-D multi-modal reward, REPS vs nDREPS vs DREPS"
env: {id: dreps_gym/Multimodal2D-v0, kwargs: {}}
n_rollouts: 100
updates: 40           # total_timesteps = n_rollouts * updates
init_std: 1.0         # initial policy N(0, init_std^2 I)
seeds: 50
threshold: -11.53     # success: reward of the policy mean within 5% of the optimum -10.98
strategies:
  reps:   {epsilon: 0.5, n_reuse: 400}
  # nDREPS: 3 repulsive clusters, no attractor
  ndreps: {}           # the defaults: up to 3 repulsive clusters, no attractor, reuse 4N
  # DREPS: up to 4 repulsive clusters (chosen by the 2-means), 1 attractive, chi = 2 epsilon
  dreps:  {}           # the defaults: epsilon 0.5, xi 5, chi 2 epsilon, up to 4 repulsive + 1 attractive clusters, reuse 4N
  # Baselines on the same env id, rollout budget and seeds; compare runs the SB3 agents only with
  # --with-sb3 or --strategy NAME
  cmaes:  {}          # pycma, default population 4 + 3 ln D (popsize: N for N), sigma0 and shape from init_std
  random: {}          # random search from the initial distribution; the mean is the best theta so far
  ppo:    {}          # SB3 agents: one step = one rollout; see trainers/experiments/baselines.py for their settings
  sac:    {}
  td3:    {}
  a2c:    {}
