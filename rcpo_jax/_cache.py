"""JAX's persistent compilation cache, on by default in a user cache folder.

A second process training the same static config loads its programs from disk instead of
compiling them. Turn it off with RCPO_JAX_NO_COMPILATION_CACHE=1; choose the folder with
RCPO_JAX_COMPILATION_CACHE=PATH. A cache folder already set for JAX (JAX_COMPILATION_CACHE_DIR
or jax.config) is left as it is.
"""

from __future__ import annotations

import os

import jax


def default_dir() -> str:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "rcpo_jax", "jax-compilation-cache")


def enable() -> str | None:
    """Point JAX's persistent cache at our folder unless switched off or set already."""
    if os.environ.get("RCPO_JAX_NO_COMPILATION_CACHE", "") not in ("", "0"):
        return None
    current = jax.config.jax_compilation_cache_dir
    if current:
        return current
    path = os.environ.get("RCPO_JAX_COMPILATION_CACHE") or default_dir()
    jax.config.update("jax_compilation_cache_dir", path)
    return path
