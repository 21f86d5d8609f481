# Pendulum-v1 behind the episodic wrapper: a SMOKE TEST, not a benchmark. A linear policy of
# (cos, sin, angular velocity) cannot swing the pendulum up (about -1,050 at best in an earlier sweep);
# the config checks that every method runs on a 200-step task with random start states (common random
# numbers inside a batch: all rows share the batch's episode seeds). 3 x 1 + 1 = 4 parameters.
#   python -m dreps_gym compare configs/pendulum.yaml --quick
name: pendulum
description: "Pendulum-v1, linear policy (4 parameters): smoke test (a linear policy cannot swing up)"
env: {id: dreps_gym/Pendulum-linear-v0, kwargs: {}}
n_rollouts: 10
updates: 10
init_std: 1.0
seeds: 2
threshold: null
strategies:
  reps:   {epsilon: 0.5, n_reuse: 30}
  dreps:  {epsilon: 0.5, n_reuse: 30, xi: 5.0, chi: 1.0, n_low: 4, n_high: 1}
  cmaes:  {}
  ars:    {}
