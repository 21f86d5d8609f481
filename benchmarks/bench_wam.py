"""Speed of the WAM bottle task and of the batched DMP.

Prints: ms per PyBullet rollout (target <= 40 ms), kinematic rollouts per second in batches of 50
(target >= 10,000/s), and the batched DMP's time per rollout against movement_primitives' ``open_loop``
for the same DMP, measured in the same run (target >= 100x faster).

    python benchmarks/bench_wam.py [--out docs/results/speed/wam.md]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from timing import best_time, run_report

from envs.dmp import DMP
from envs.wam.bottles import WamBottlesEnv

BATCH = 50


def bench_pybullet(thetas: np.ndarray) -> tuple[float, float]:
    """(ms per rollout through ``step``, ms per rollout through ``evaluate_batch``)."""
    env = WamBottlesEnv(backend="pybullet")
    try:
        env.reset(seed=0)
        env.step(thetas[0])
        single = best_time(lambda: [env.step(theta) for theta in thetas[:10]], 3) / 10
        batch = best_time(lambda: env.evaluate_batch(thetas), 3) / len(thetas)
    finally:
        env.close()
    return 1e3 * single, 1e3 * batch


def bench_kinematic(thetas: np.ndarray) -> float:
    """Rollouts per second, batches of :data:`BATCH`."""
    env = WamBottlesEnv(backend="kinematic")
    env.reset(seed=0)
    batches = thetas.reshape(-1, BATCH, thetas.shape[1])
    elapsed = best_time(lambda: [env.evaluate_batch(batch) for batch in batches], 5)
    return len(thetas) / elapsed


def bench_dmp() -> tuple[float, dict[str, float]]:
    """(µs per rollout of our DMP in batches of 50, {step function: µs per movement_primitives rollout})."""
    from movement_primitives import dmp as reference_dmp

    dmp = DMP(n_dofs=2, n_basis=10, execution_time=2.0, dt=0.01)
    weights = np.random.default_rng(0).normal(scale=100.0, size=(BATCH, 2, 10))
    start, goal = np.array([0.0, 0.0]), np.array([0.7, 0.0])
    ours = best_time(lambda: dmp.rollout(weights, start, goal), 50) / BATCH

    reference = reference_dmp.DMP(2, execution_time=2.0, dt=0.01, n_weights_per_dim=10, int_dt=0.001)
    reference.configure(start_y=start, goal_y=goal)
    theirs = {}
    for step_function in ("euler-cython", "rk4-cython", "euler"):

        def run(step_function: str = step_function) -> None:
            for w in weights[:5]:
                reference.forcing_term.weights_[:] = w
                reference.open_loop(step_function=step_function)

        try:
            theirs[step_function] = best_time(run, 3) / 5
        except KeyError:  # the Cython extension is optional in movement_primitives
            continue
    return 1e6 * ours, {name: 1e6 * t for name, t in theirs.items()}


def main() -> None:
    thetas = np.random.default_rng(0).normal(size=(20 * BATCH, 20))
    single_ms, batch_ms = bench_pybullet(thetas[:20])
    rate = bench_kinematic(thetas)
    ours_us, theirs = bench_dmp()
    print("| measurement (WAM bottles, D = 20) | result | target |")
    print("|---|---|---|")
    print(f"| PyBullet rollout via `step` | {single_ms:.1f} ms | ≤ 40 ms |")
    print(f"| PyBullet rollout via `evaluate_batch` | {batch_ms:.1f} ms | ≤ 40 ms |")
    print(f"| kinematic backend, batches of {BATCH} | {rate:,.0f} rollouts/s | ≥ 10,000/s |")
    print(
        f"| batched DMP (2 DoF × 10 Gaussians, 201 steps, batch {BATCH}) | {ours_us:.2f} µs per rollout | |"
    )
    for name, us in theirs.items():
        print(
            f"| movement_primitives `open_loop` ({name}) | {us:.1f} µs per rollout: "
            f"ours {us / ours_us:,.0f}× faster | ≥ 100× |"
        )


if __name__ == "__main__":
    run_report(__doc__, main)
