"""Compiled programs: one AOT compilation per static config, the member sharding, the disk cache.

`compiled(config, ...)` lowers and compiles a sweep program for a number of members and
keeps it for the process: any two configs with the same static fields share it. JAX's
persistent compilation cache is turned on by the first `train` or `sweep` (not by
`import rcpo_jax`), in a user cache folder, so a second process loads its programs from
disk. RCPO_JAX_NO_COMPILATION_CACHE=1 turns it off; RCPO_JAX_COMPILATION_CACHE=PATH moves
it; a cache folder already set for JAX (JAX_COMPILATION_CACHE_DIR or jax.config) is kept.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from rcpo_jax.config import Config, stack_hyperparams
from rcpo_jax.program import make_program


def default_cache_dir() -> str:
    """Where the persistent compilation cache goes unless told otherwise."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "rcpo_jax", "jax-compilation-cache")


def enable_compilation_cache() -> str | None:
    """Point JAX's persistent cache at our folder unless switched off or set already.

    Returns the folder in use, or None when the cache is off.
    """
    if os.environ.get("RCPO_JAX_NO_COMPILATION_CACHE", "") not in ("", "0"):
        return None
    current = jax.config.jax_compilation_cache_dir
    if current:
        return current
    path = os.environ.get("RCPO_JAX_COMPILATION_CACHE") or default_cache_dir()
    jax.config.update("jax_compilation_cache_dir", path)
    return path


def member_sharding(devices: Sequence[jax.Device]) -> NamedSharding | None:
    """The sharding that splits the leading (member) axis over `devices`; None for one device."""
    if len(devices) <= 1:
        return None
    return NamedSharding(Mesh(np.asarray(devices), ("members",)), PartitionSpec("members"))


_COMPILED: dict[tuple, tuple[Any, Any]] = {}


def state_shapes(config: Config, num_members: int, devices: Sequence[jax.Device]) -> Any:
    """Shapes, dtypes and shardings of an M-member TrainState, without compiling anything."""
    static = config.program_only()
    program = make_program(static, chunk_updates=1, members=num_members)
    shapes = jax.eval_shape(jax.vmap(program.init), stack_hyperparams([static] * num_members))
    sharding = member_sharding(devices)  # None: the default device
    return jax.tree.map(lambda s: jax.ShapeDtypeStruct(s.shape, s.dtype, sharding=sharding), shapes)


# The shortest compiled chunk: chunks of 1 to 8 updates (the default chunk, a tenth of the run,
# for every run of up to 80 updates) share one program.
MIN_SCAN_LENGTH = 8


def scan_length(chunk_updates: int) -> int:
    """The compiled chunk's length for a chunk of `chunk_updates`: the next power of two, at
    least `MIN_SCAN_LENGTH`.

    The program skips the updates past `num_active`, so one compilation serves every chunk
    up to its length: runs of other lengths (whose default chunk is a tenth of the run)
    share it. A skipped update costs one `lax.cond` and returns zeros that the host drops.
    """
    return max(MIN_SCAN_LENGTH, 1 << (chunk_updates - 1).bit_length())


def compiled(
    config: Config,
    chunk_updates: int,
    num_members: int,
    freeze_diverged: bool = False,
    devices: Sequence[jax.Device] | None = None,
):
    """(init, run, compile_seconds) compiled for `num_members` members, cached per static config.

    `run(state, hp, num_active)` performs `num_active` updates, at most
    `scan_length(chunk_updates)`. Traced fields are arguments, so any two configs with the
    same static fields share one compilation, and so do runs of other lengths
    (`total_timesteps` is read from `hp.num_updates`) and chunks of the same `scan_length`.
    A call that finds its program compiled costs no compile time: `compile_seconds` is what
    this call spent compiling, 0.0 then. The program is built from the static fields alone
    (`config.program_only()`), the same thing the cache key holds. With several `devices`
    the member axis is sharded over them (`num_members` must divide evenly: the runner pads).
    """
    devices = tuple(devices or jax.devices()[:1])
    static = config.program_only()
    length = scan_length(chunk_updates)
    key = (static.static_key(), length, num_members, freeze_diverged, devices)
    if key not in _COMPILED:
        program = make_program(static, length, freeze_diverged, num_members)
        hp = stack_hyperparams([static] * num_members)
        sharding = member_sharding(devices)
        vmapped_init = jax.vmap(program.init)
        vmapped_run = jax.vmap(program.run, in_axes=(0, 0, None))
        if sharding is None:
            init_fn, run_fn = jax.jit(vmapped_init), jax.jit(vmapped_run, donate_argnums=0)
        else:
            # Every leaf of the state and the hyperparameters leads with the member axis, so
            # one NamedSharding over that axis places each device's share of members on it.
            replicated = NamedSharding(sharding.mesh, PartitionSpec())
            init_fn = jax.jit(vmapped_init, in_shardings=sharding, out_shardings=sharding)
            run_fn = jax.jit(
                vmapped_run,
                in_shardings=(sharding, sharding, replicated),
                out_shardings=(sharding, sharding),
                donate_argnums=0,
            )
        start = time.perf_counter()
        init = init_fn.lower(hp).compile()
        state_shape = jax.eval_shape(vmapped_init, hp)
        run = run_fn.lower(state_shape, hp, jnp.int32(0)).compile()
        _COMPILED[key] = (init, run)
        return init, run, time.perf_counter() - start
    return (*_COMPILED[key], 0.0)
