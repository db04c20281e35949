"""Child processes of the tests run in a temporary folder, never in the project root, so that
whatever they write there (MuJoCo's MUJOCO_LOG.TXT, a stray output) lands in the test's own
folder; conftest.py checks that the root holds no new file after the session."""

import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CHILD_CACHE = "RCPO_JAX_TEST_CHILD_CACHE"  # the children's shared compilation cache folder


def child_env(env: dict | None = None, *, shared_cache: bool = True) -> dict:
    """`env` (default: this process's) on CPU, with the project root first on PYTHONPATH (the
    child's working directory is not the root, so `-m rcpo_jax` and `-m benchmarks.x` need it).

    With `shared_cache`, the children share the test session's persistent compilation cache
    (a folder conftest.py makes, which the tests' own processes use too), so a program that
    several processes compile (the kill-and-resume scripts, the CLI runs) is compiled once.
    """
    env = dict(os.environ if env is None else env)
    env.setdefault("JAX_PLATFORMS", "cpu")
    env["PYTHONPATH"] = os.pathsep.join(p for p in (ROOT, env.get("PYTHONPATH")) if p)
    if shared_cache and os.environ.get(CHILD_CACHE):
        env.pop("RCPO_JAX_NO_COMPILATION_CACHE", None)
        env.pop("JAX_COMPILATION_CACHE_DIR", None)
        env["RCPO_JAX_COMPILATION_CACHE"] = os.environ[CHILD_CACHE]
    return env


def root_entries() -> set[str]:
    """What the project root holds, caches left out."""
    caches = {".pytest_cache", ".ruff_cache", "__pycache__", ".hypothesis", ".venv"}
    return set(os.listdir(ROOT)) - caches
