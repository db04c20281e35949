"""Modules that an extra installs (`scripts/setup.sh dev`): required under CI, optional here.

Under CI (`CI` set to true, as `.ci/run` and hosted CI do) a missing one is an import error
that fails the run; elsewhere the tests that need it are skipped with a reason, so that a
checkout without the extra still runs the rest.
"""

import importlib
import os

import pytest


def under_ci() -> bool:
    return os.environ.get("CI", "").lower() in ("1", "true", "yes")


def extra(name: str):
    """`import name`, or (outside CI only) skip the calling test or module."""
    if under_ci():
        return importlib.import_module(name)
    return pytest.importorskip(name, reason=f"{name} is not installed (scripts/setup.sh dev)")
