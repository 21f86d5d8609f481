"""dreps-gym: Dual REPS (DREPS) and REPS episodic policy search, numpy/scipy core.

Importing this package registers the Gymnasium ids (``dreps_gym/Multimodal2D-v0``,
``dreps_gym/WamBottles-v0``, ``dreps_gym/WamCircle-v0``). The core never imports torch, SB3 or pybullet.
"""

import sys as _sys

if _sys.argv[:1] == ["-m"]:  # ``python -m dreps_gym`` is importing its own package: the command has begun
    from dreps_gym._command_start import exit_130_on_ctrl_c

    exit_130_on_ctrl_c()

from dreps_gym.clustering import cluster_samples
from dreps_gym.dreps import dreps_dual, dreps_weights, update_policy
from dreps_gym.gaussian import Gaussian
from dreps_gym.registration import ENV_IDS, register_envs
from dreps_gym.reps import reps_dual, reps_weights

__version__ = "0.2.0"

__all__ = [
    "ENV_IDS",
    "Gaussian",
    "__version__",
    "cluster_samples",
    "dreps_dual",
    "dreps_weights",
    "register_envs",
    "reps_dual",
    "reps_weights",
    "update_policy",
]

register_envs()
