"""A core-only install (numpy, scipy, Gymnasium): the core works, and every feature of a missing extra
fails with one ImportError naming the extra, from Python and from the command line.

CI runs it in a fresh venv holding only ``pip install -e .`` (``.ci/core_only.sh``); the tests run it with
``--simulate``, which hides every extra's modules from this interpreter instead.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def hide_extras() -> None:
    """Make every extra's module unimportable here (``import x`` raises ModuleNotFoundError)."""
    sys.path.insert(0, str(ROOT))
    from dreps_gym.extras import EXTRAS

    for name in EXTRAS:
        sys.modules[name] = None  # type: ignore[assignment]


def expect_extra(action: Callable[[], object], extra: str, what: str) -> None:
    hint = f'pip install "dreps-gym[{extra}]"'
    try:
        action()
    except ImportError as err:
        message = str(err)
        if hint not in message or "\n" in message:
            raise SystemExit(f"{what}: no one-line ImportError naming {hint}: {message!r}") from err
        print(f"ok  {what}: {message}")
        return
    raise SystemExit(f"{what}: no ImportError without the {extra} extra")


def main() -> int:
    if "--simulate" in sys.argv:
        hide_extras()
    import gymnasium as gym
    import numpy as np

    import dreps_gym
    from dreps_gym import Gaussian, update_policy

    policy = Gaussian(np.zeros(2), np.eye(2))
    thetas = policy.sample(50, np.random.default_rng(0))
    _, info = update_policy(thetas, -np.sum(thetas**2, axis=1), policy)
    print(f"ok  the core alone: one update, guard {info['guard']}, KL {info['kl']:.3f}")
    from trainers.strategies import make_strategy

    make_strategy("dreps", np.zeros(2), np.eye(2), seed=0).ask(10)
    print("ok  make_strategy('dreps') without any extra")

    def trainer() -> object:
        from trainers import DREPS

        return DREPS

    expect_extra(trainer, "sb3", "from trainers import DREPS")
    expect_extra(lambda: make_strategy("cmaes", np.zeros(2), np.eye(2), seed=0).ask(4), "baselines", "cmaes")
    expect_extra(lambda: make_strategy("lra-cma", np.zeros(2), np.eye(2), seed=0), "cmaes", "lra-cma")
    expect_extra(lambda: gym.make("dreps_gym/WamBottles-v0"), "bullet", "gym.make WamBottles")
    assert dreps_gym.__version__
    return command_line()


def command_line() -> int:
    """``python -m dreps_gym train`` without the sb3 extra: one line naming it, exit code 2."""
    if "--simulate" in sys.argv:
        return 0  # the interpreter's modules cannot be hidden from a child process; the venv run checks it
    result = subprocess.run(
        [sys.executable, "-m", "dreps_gym", "train", str(ROOT / "configs" / "multimodal2d.yaml")],
        capture_output=True, text=True, check=False, env={**os.environ, "PYTHONPATH": str(ROOT)},
    )  # fmt: skip
    lines = result.stderr.strip().splitlines()
    if result.returncode != 2 or len(lines) != 1 or 'pip install "dreps-gym[sb3]"' not in lines[0]:
        raise SystemExit(f"train without sb3: exit {result.returncode}, stderr {result.stderr!r}")
    print(f"ok  python -m dreps_gym train: {lines[0]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
