"""A pytest plugin (loaded by conftest.py): in CI (``CI=true``) a test skipped for a missing module that an
installed extra provides is a failure.

CI installs every extra (``pip install -e ".[all]"``), so a skip there for such a module means a broken
dependency (cocopp importing an undeclared ``six``, say), not an optional feature: it must fail, or the
test silently never runs. Outside CI the skip stays a skip.
"""

from __future__ import annotations

import importlib.util
import os
import re
from collections.abc import Generator
from typing import Any

import pytest

from dreps_gym.extras import EXTRAS

#: Modules of the ``test`` extra, which CI installs too.
TEST_EXTRA = ("pytest", "hypothesis", "movement_primitives", "pytransform3d", "importlinter", "mypy")
_COULD_NOT_IMPORT = re.compile(r"could not import '([\w.]+)'")


def in_ci() -> bool:
    return os.environ.get("CI", "").lower() == "true"


def provided_by_an_extra(module: str) -> bool:
    """True if an extra of this project installs ``module``, or it is importable after all."""
    root = module.split(".")[0]
    if root in EXTRAS or root in TEST_EXTRA:
        return True
    try:
        return importlib.util.find_spec(root) is not None
    except (ImportError, ValueError):
        return False


def skip_message(longrepr: Any) -> str:
    """The reason text of a skip report (a ``(path, line, message)`` tuple or a text)."""
    if isinstance(longrepr, tuple) and len(longrepr) == 3:
        return str(longrepr[2])
    return str(longrepr)


def _fail_if_extra_missing(report: Any) -> None:
    if not (in_ci() and report.skipped):
        return
    message = skip_message(report.longrepr)
    match = _COULD_NOT_IMPORT.search(message)
    if match and provided_by_an_extra(match.group(1)):
        report.outcome = "failed"
        report.longrepr = (
            f"skipped in CI, where every extra is installed: {message} "
            "(a dependency of that extra is missing: declare it in pyproject.toml)"
        )


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]) -> Generator[None, Any, None]:
    outcome = yield
    _fail_if_extra_missing(outcome.get_result())


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector: pytest.Collector) -> Generator[None, Any, None]:
    outcome = yield
    _fail_if_extra_missing(outcome.get_result())
