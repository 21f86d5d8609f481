# Per-env defaults of `python -m dreps_gym train --env ID` (rl-baselines3-zoo's hyperparams shape: one
# entry per Gymnasium id). Shared keys apply to every strategy; a strategy's own section (dreps, ndreps,
# reps, cmaes, lra-cma, sep-cma, random, ars) adds its parameters and may override a shared key.
# `--params key:value` overrides either. An id missing here gets the fallback rule (docs/gymnasium.md, "Training from the command line").
#
#   policy                  linear (ARS' linear policy on normalised observations), rbf or dmp (open loop)
#   normalize_observations  the linear policy's running observation normalisation (ARS V2)
#   n_episodes              episodes per θ (their mean return is the reward)
#   n_rollouts              θ per update (N; CMA-ES uses it as its population)
#   init_std                initial policy N(0, init_std² I) over θ
#   episodes                the training budget in episodes (--episodes overrides it)
#   threshold               success: the env spec's reward_threshold, or the ARS paper's for MuJoCo
#                           (Mania, Guy & Recht 2018, Table 1: Swimmer 325, Hopper 3120, HalfCheetah 3430,
#                           Walker2d 4390); null where neither exists
#   evaluation              how the policy mean is scored (optional): {n_episodes: 10, every: E training
#                           episodes (default: about 20 scores a run), final_episodes: 100}
#
# Every method trains on the env's own, unshaped reward (no alive-bonus offsets or other shaping for one
# method alone), and every score is the unshaped return on evaluation seeds training never draws.
#
# How each row was measured: benchmarks/bench_zoo.py (docs/results/gym/benchmark.md).

Pendulum-v1:
  policy: linear
  normalize_observations: true
  n_episodes: 1
  n_rollouts: 10
  init_std: 1.0
  episodes: 300
  threshold: null          # no spec threshold; a linear policy cannot swing up (about -1,050 at best)
  dreps: {}                # DREPS' defaults (reuse 4N)
  reps: {n_reuse: 40}      # 4N as DREPS (REPS' own default is the paper's 400)
  ars: {}

MountainCarContinuous-v0:
  policy: linear
  normalize_observations: true
  n_episodes: 1
  n_rollouts: 10
  init_std: 1.0
  episodes: 150
  threshold: 90.0
  dreps: {}                # DREPS' defaults (reuse 4N)
  reps: {n_reuse: 40}      # 4N as DREPS (REPS' own default is the paper's 400)
  ars: {}

InvertedPendulum-v5:
  policy: linear
  normalize_observations: true
  n_episodes: 1
  n_rollouts: 10
  init_std: 0.5
  episodes: 300
  threshold: 950.0
  dreps: {}                # DREPS' defaults (reuse 4N)
  reps: {n_reuse: 40}      # 4N as DREPS (REPS' own default is the paper's 400)
  ars: {}

InvertedDoublePendulum-v5:
  policy: linear
  normalize_observations: true
  n_episodes: 1
  n_rollouts: 10
  init_std: 0.5
  episodes: 500
  threshold: 9100.0
  dreps: {}                # DREPS' defaults (reuse 4N)
  reps: {n_reuse: 40}      # 4N as DREPS (REPS' own default is the paper's 400)
  ars: {}

Reacher-v5:
  policy: linear
  normalize_observations: true
  n_episodes: 1
  n_rollouts: 16
  init_std: 0.3
  episodes: 2000
  threshold: -3.75
  dreps: {}                # DREPS' defaults (reuse 4N)
  reps: {n_reuse: 64}      # 4N as DREPS (REPS' own default is the paper's 400)
  ars: {}

Swimmer-v5:
  policy: linear
  normalize_observations: true
  n_episodes: 1
  n_rollouts: 20
  init_std: 1.0
  episodes: 500
  threshold: 325.0
  dreps: {}                # DREPS' defaults (reuse 4N)
  reps: {n_reuse: 80}      # 4N as DREPS (REPS' own default is the paper's 400)
  ars: {n_delta: 1, n_top: 1, learning_rate: 0.02, delta_std: 0.01}

Hopper-v5:
  policy: linear
  normalize_observations: true
  n_episodes: 1
  n_rollouts: 16
  init_std: 0.1
  episodes: 2000
  threshold: 3120.0
  dreps: {}                # DREPS' defaults (reuse 4N)
  reps: {n_reuse: 64}      # 4N as DREPS (REPS' own default is the paper's 400)
  ars: {n_delta: 8, n_top: 4, learning_rate: 0.01, delta_std: 0.025}

HalfCheetah-v5:
  policy: linear
  normalize_observations: true
  n_episodes: 1
  n_rollouts: 20
  init_std: 0.1
  episodes: 2000
  threshold: 3430.0
  dreps: {}                # DREPS' defaults (reuse 4N)
  reps: {n_reuse: 80}      # 4N as DREPS (REPS' own default is the paper's 400)
  ars: {n_delta: 32, n_top: 4, learning_rate: 0.02, delta_std: 0.03}

Walker2d-v5:
  policy: linear
  normalize_observations: true
  n_episodes: 1
  n_rollouts: 20
  init_std: 0.1
  episodes: 1000
  threshold: 4390.0
  dreps: {}                # DREPS' defaults (reuse 4N)
  reps: {n_reuse: 80}      # 4N as DREPS (REPS' own default is the paper's 400)
  ars: {n_delta: 40, n_top: 30, learning_rate: 0.03, delta_std: 0.025}

LunarLanderContinuous-v3:   # needs Box2D: pip install "dreps-gym[box2d]"
  policy: linear
  normalize_observations: true
  n_episodes: 1
  n_rollouts: 16
  init_std: 0.5
  episodes: 1000
  threshold: 200.0
  dreps: {}                # DREPS' defaults (reuse 4N)
  reps: {n_reuse: 64}      # 4N as DREPS (REPS' own default is the paper's 400)
  ars: {}
