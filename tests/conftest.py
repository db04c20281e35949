import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")
# Tests compile from scratch, so that compile-count tests see what they measure; the
# persistent cache itself is tested in a subprocess (test_cli_and_io.py).
os.environ.setdefault("RCPO_JAX_NO_COMPILATION_CACHE", "1")
