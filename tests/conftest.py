import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")
# Tests compile from scratch, so that compile-count tests see what they measure; the
# persistent cache itself is tested in a subprocess (test_cli_and_io.py).
os.environ.setdefault("RCPO_JAX_NO_COMPILATION_CACHE", "1")

try:  # Gymnasium's reference envs compile the same MJCF: keep MuJoCo's log out of the tree.
    import warnings

    import mujoco

    mujoco.set_mju_user_warning(lambda message: warnings.warn(f"MuJoCo: {message}", stacklevel=1))
except ModuleNotFoundError:
    pass
