"""Find an S path between the bottles with DREPS on the kinematic backend, then replay it in PyBullet.

The paper's setting (Sec. III-B): 50 rollouts per update, up to 100 updates, initial policy N(0, I),
ε = 0.5, ξ = 5, χ = 2ε, reward eq. (14). The search stops as soon as the policy mean succeeds (crosses
between the bottles and knocks nothing); the mean is then replayed with physics, and with
``--render out.png`` the PyBullet top view of the replay is saved.

    python benchmarks/bottles_dreps_demo.py [--seed 0] [--strategy dreps] [--render replay.png]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from envs.wam.bottles import WamBottlesEnv
from trainers.strategies import make_strategy

N_ROLLOUTS = 50
MAX_UPDATES = 100


def search(strategy_name: str, seed: int) -> tuple[np.ndarray, int]:
    """Run the strategy on the kinematic backend; return the final policy mean and the updates used."""
    env = WamBottlesEnv(backend="kinematic", reward="paper14")
    env.reset(seed=seed)
    dim = env.param_dim
    strategy = make_strategy(strategy_name, np.zeros(dim), np.eye(dim), seed=seed, epsilon=0.5, n_reuse=200)
    for update in range(1, MAX_UPDATES + 1):
        thetas = strategy.ask(N_ROLLOUTS)
        rewards, _ = env.evaluate_batch(thetas)
        strategy.tell(thetas, rewards)
        mean_reward, mean_info = env.evaluate_batch(strategy.mean)
        if update % 10 == 0 or mean_info["success"][0]:
            print(
                f"update {update:3d}: batch mean reward {rewards.mean():7.3f}, policy mean reward "
                f"{mean_reward[0]:7.3f}, down {mean_info['bottles_down'][0]}, "
                f"crossed {mean_info['crossed'][0]}"
            )
        if mean_info["success"][0]:
            return strategy.mean, update
    return strategy.mean, MAX_UPDATES


def replay(theta: np.ndarray, render_path: str | None) -> None:
    """Run ``theta`` in PyBullet and report (and optionally draw) what physics made of it."""
    env = WamBottlesEnv(
        backend="pybullet", reward="paper14", render_mode="rgb_array" if render_path else None
    )
    try:
        env.reset(seed=0)
        _, reward, _, _, info = env.step(theta.astype(np.float32))
        print(
            f"PyBullet replay: reward {reward:.3f}, bottles down {info['bottles_down']}, crossed "
            f"{info['crossed']}, success {info['success']}, "
            f"tracking error {1e3 * info['tracking_error']:.2f} mm"
        )
        if render_path:
            _save_png(env.render(), render_path)
            print(f"top view saved to {render_path}")
    finally:
        env.close()


def _save_png(image: np.ndarray, path: str) -> None:
    """Write an RGB array as PNG with the standard library only (zlib + struct)."""
    import struct
    import zlib

    height, width, _ = image.shape
    raw = b"".join(b"\x00" + image[row].tobytes() for row in range(height))

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    png = (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(raw))
        + chunk(b"IEND", b"")
    )
    Path(path).write_bytes(png)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--strategy", default="dreps", help="reps, ndreps or dreps")
    parser.add_argument("--render", default=None, help="save the PyBullet top view of the replay (PNG)")
    args = parser.parse_args()
    start = time.perf_counter()
    theta, updates = search(args.strategy, args.seed)
    elapsed = time.perf_counter() - start
    print(f"{args.strategy}: {updates} updates ({updates * N_ROLLOUTS} rollouts), {elapsed:.1f} s")
    replay(theta, args.render)


if __name__ == "__main__":
    main()
