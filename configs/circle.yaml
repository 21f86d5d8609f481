# The paper's uni-modal task (Colomé & Torras 2017, Sec. III-C, Fig. 12), re-created: the WAM's wrist
# must follow the circle best fitting a (synthetic, deliberately inaccurate) 20 s kinesthetic
# demonstration; joint-space DMP with 12 Gaussians per DoF x 7 DoF = 84 parameters, theta = 0 replays the
# demonstration. Cost = mean wrist-to-reference distance [m] + 0.1 * mean squared joint acceleration.
# From the paper: 12 Gaussians, 84 parameters, 20 s, 50 learning experiments, N(0, I) start, and the
# REPS/DREPS settings of its other experiments (epsilon = 0.5, xi = 5, chi = 2 epsilon, up to 4 repulsive
# and 1 attractive cluster). Not in the paper, chosen here: 50 rollouts per update (as in its bottle
# experiment), 30 updates, reuse of up to 200 earlier rollouts.
# Measured (benchmarks/bench_circle.py, 10 seeds): after 30 updates both cut the cost of the policy mean by
# 53 % (0.0242 -> 0.0114) and end within 0.1 % of each other.
#   python -m dreps_gym train configs/circle.yaml --strategy dreps --seed 0
#   python -m dreps_gym compare configs/circle.yaml --seeds 50         # REPS family, CMA-ES, random;
#       --with-sb3 adds the SB3 agents: far longer (84-D actions), run them with few seeds
#   python benchmarks/bench_circle.py            # REPS vs DREPS on this config, and rollout speed
name: circle
description: "Paper Sec. III-C, Fig. 12: WAM wrist circle, 84 DMP parameters, REPS vs DREPS (uni-modal)"
env: {id: dreps_gym/WamCircle-v0, kwargs: {}}
n_rollouts: 50
updates: 30           # total_timesteps = n_rollouts * updates
init_std: 1.0         # initial policy N(0, init_std^2 I)
seeds: 50             # the paper's 50 learning experiments
threshold: null       # no success threshold: the paper compares learning curves
strategies:
  reps:  {epsilon: 0.5, n_reuse: 200}
  dreps:  {}           # the defaults: epsilon 0.5, xi 5, chi 2 epsilon, up to 4 repulsive + 1 attractive clusters, reuse 4N
  # Baselines on the same env id, rollout budget and seeds; compare runs the SB3 agents only with
  # --with-sb3 or --strategy NAME
  cmaes:  {}          # pycma, default population 4 + 3 ln D (popsize: N for N), sigma0 and shape from init_std
  random: {}          # random search from the initial distribution; the mean is the best theta so far
  ppo:    {}          # SB3 agents: one step = one rollout; see trainers/experiments/baselines.py for their settings
  sac:    {}
  td3:    {}
  a2c:    {}
