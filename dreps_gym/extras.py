"""Optional extras: which ``pip install "dreps-gym[EXTRA]"`` provides a missing module, and one error for it.

Everything beyond numpy, scipy and Gymnasium is an extra, imported where it is first needed. When it is
missing, the user gets one :class:`MissingExtraError` naming what needed it and the install line, from
Python (``from trainers import DREPS``, ``make_strategy("cmaes", ...)``, ``gym.make`` of a WAM task) and
from the command line alike. It is a ``ModuleNotFoundError``, so code that tests for an optional package
keeps working. Standard library only.
"""

from __future__ import annotations

import contextlib
import importlib
from collections.abc import Iterator
from types import ModuleType

#: Top-level module -> the extra that installs it.
EXTRAS: dict[str, str] = {
    "stable_baselines3": "sb3",
    "torch": "sb3",
    "tensorboard": "sb3",
    "tqdm": "sb3",
    "rich": "sb3",
    "yaml": "sb3",
    "matplotlib": "sb3",
    "pybullet": "bullet",
    "pybullet_utils": "bullet",
    "cma": "baselines",
    "cmaes": "cmaes",
    "optuna": "tune",
    "joblib": "baselines",
    "ray": "ray",
    "cocoex": "coco",
    "cocopp": "coco",
    "six": "coco",
    "PIL": "replay",
    "mujoco": "mujoco",
    "sb3_contrib": "ars",
    "mkdocs": "docs",
    "Box2D": "box2d",
    "imageio_ffmpeg": "video",
    "rliable": "gymbench",
    "evotorch": "gymbench",
}


class MissingExtraError(ModuleNotFoundError):
    """An optional package is not installed; the message names what needs it and how to install it."""


def install_line(module: str) -> str:
    """The command that installs ``module``: the project's extra when one provides it."""
    extra = EXTRAS.get(module.split(".")[0])
    return f'pip install "dreps-gym[{extra}]"' if extra else f"pip install {module.split('.')[0]}"


def missing(module: str, purpose: str) -> MissingExtraError:
    """The error for ``purpose`` needing ``module``, which is not installed (one line: what, why, how)."""
    root = module.split(".")[0]
    error = MissingExtraError(f"{purpose}: {root} is not installed; install it with: {install_line(root)}")
    error.name = root
    return error


def require(module: str, purpose: str) -> ModuleType:
    """Import ``module`` for ``purpose``; a missing extra is one :class:`MissingExtraError`."""
    with extra_hint(purpose):
        return importlib.import_module(module)


@contextlib.contextmanager
def extra_hint(purpose: str) -> Iterator[None]:
    """Turn a ``ModuleNotFoundError`` of an extra's module raised inside into a :class:`MissingExtraError`.

    A module of the project itself or of an unknown package is re-raised unchanged: that is a bug or a
    broken install, not a missing extra.
    """
    try:
        yield
    except MissingExtraError:
        raise
    except ModuleNotFoundError as err:
        if (err.name or "").split(".")[0] not in EXTRAS:
            raise
        raise missing(err.name or "", purpose) from err


def describe(error: ModuleNotFoundError) -> str:
    """One line for the command line: the error's own message if it names the extra, else a hint."""
    if isinstance(error, MissingExtraError):
        return str(error)
    return f"{error.name} is not installed; install it with: {install_line(error.name or '')}"
