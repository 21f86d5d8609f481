# The paper's WAM bottle task with the crossing penalty (Colomé & Torras 2017, Sec. III-B, eq. 14):
#   R = -2 N_down - 0.15 L[m] - 4 I_not_crossed.
# 20 DMP weights (10 Gaussians for each of x and y), theta = 0 is the straight line that knocks both
# bottles (R ≈ -8.1). N = 50 rollouts per update, 100 updates, 50 experiments, same algorithm
# parameters as the 2-D task (epsilon = 0.5, xi = 5, chi = 2 epsilon). Success: the policy mean crosses
# between the bottles without knocking any, i.e. R > -1 (the blue solutions of Fig. 10).
# The kinematic backend makes the 50 x 50 x 5000 rollouts cheap; use backend: pybullet for physics.
#   python -m dreps_gym train configs/bottles.yaml --strategy dreps --seed 0
#   python -m dreps_gym compare configs/bottles.yaml --seeds 50        # REPS family, CMA-ES, random; its wall
#       and CPU time: docs/results/compare/bottles/headline.md. --with-sb3 adds PPO, SAC, TD3, A2C (slow)
name: bottles
description: "Paper Sec. III-B, eq. (14): WAM bottle avoidance with the crossing penalty, REPS vs nDREPS vs DREPS"
# The bottles stand at 42 % and 58 % of the start-goal line (the env's default is 30 % / 70 %): close
# together, an S between them is rare under N(0, I) (0 in 4,000 samples) while paths around both on one
# side are common (43 %), which is what made the paper's REPS settle for the wrong kind of path. With the
# default spacing 3.4 % of the first samples are already S paths and every strategy, random search
# included, solves the task at once.
env: {id: dreps_gym/WamBottles-v0, kwargs: {backend: kinematic, reward: paper14, layout: {bottle_fractions: [0.42, 0.58]}}}
n_rollouts: 50
updates: 100          # total_timesteps = n_rollouts * updates
init_std: 1.0         # initial policy N(0, init_std^2 I)
seeds: 50
threshold: -1.0       # success threshold on the reward of the policy mean
strategies:
  reps:   {epsilon: 0.5, n_reuse: 200}
  # nDREPS: 3 repulsive clusters, no attractor
  ndreps: {}           # the defaults: up to 3 repulsive clusters, no attractor, reuse 4N
  # DREPS: up to 4 repulsive clusters (chosen by the 2-means), 1 attractive
  dreps:  {}           # the defaults: epsilon 0.5, xi 5, chi 2 epsilon, up to 4 repulsive + 1 attractive clusters, reuse 4N
  # Baselines on the same env id, rollout budget and seeds; compare runs the SB3 agents only with
  # --with-sb3 or --strategy NAME
  cmaes:  {}          # pycma, default population 4 + 3 ln D (popsize: N for N), sigma0 and shape from init_std
  random: {}          # random search from the initial distribution; the mean is the best theta so far
  ppo:    {}          # SB3 agents: one step = one rollout; see trainers/experiments/baselines.py for their settings
  sac:    {}
  td3:    {}
  a2c:    {}
