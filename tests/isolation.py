"""Child processes of the tests run in a temporary folder, never in the project root, so that
whatever they write there (MuJoCo's MUJOCO_LOG.TXT, a stray output) lands in the test's own
folder; conftest.py checks that the root holds no new file after the session."""

import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def child_env(env: dict | None = None) -> dict:
    """`env` (default: this process's) on CPU, with the project root first on PYTHONPATH (the
    child's working directory is not the root, so `-m rcpo_jax` and `-m benchmarks.x` need it)."""
    env = dict(os.environ if env is None else env)
    env.setdefault("JAX_PLATFORMS", "cpu")
    env["PYTHONPATH"] = os.pathsep.join(p for p in (ROOT, env.get("PYTHONPATH")) if p)
    return env


def root_entries() -> set[str]:
    """What the project root holds, caches left out."""
    caches = {".pytest_cache", ".ruff_cache", "__pycache__", ".hypothesis", ".venv"}
    return set(os.listdir(ROOT)) - caches
