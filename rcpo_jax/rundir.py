"""A run directory: config, metrics log (JSON lines, optional TensorBoard) and checkpoints.

Layout:
    run_dir/config.json                  the Config and sweep axes of the run
    run_dir/metrics.jsonl                one line per update: every metric, a list over members
    run_dir/eval.jsonl                   periodic evaluations, when asked for
    run_dir/tensorboard/                 event files, when asked for
    run_dir/checkpoints/update_N/        state.npz (every leaf of the TrainState, MJX's
                                         zero-size ones too), metrics.npz (updates 1..N) and
                                         manifest.json (leaf shapes and dtypes)
    run_dir/policy/                      the final policy (rcpo_jax.load)

A checkpoint is written into `update_N.tmp/` and renamed to `update_N/` only once complete,
so a run killed mid-write never leaves a half-written newest checkpoint; the newest two are
kept. A checkpoint that cannot be read (truncated, garbled) is reported in one line and the
run resumes from the one before it. The log is written before each checkpoint, so it is
never behind the newest one. Nothing is ever overwritten silently: an existing run
directory is resumed or refused.
"""

from __future__ import annotations

import json
import os
import shutil
import warnings
import zipfile
import zlib
from typing import Any

import jax
import numpy as np

from rcpo_jax import jsonio
from rcpo_jax.config import Config
from rcpo_jax.envs.base import take_members
from rcpo_jax.paths import check_new_path

CONFIG_FILE = "config.json"
METRICS_FILE = "metrics.jsonl"
KEEP_CHECKPOINTS = 2
# 2: the multiplier's state gained Adam's moments (lagrange_optimizer) and the optimizers lost
# their schedule's step count (the rate follows the update index), 2026-12-17; a checkpoint
# of another format is reported as such and kept, never read as damage.
FORMAT = "rcpo_jax-checkpoint-2"
_FORMAT_PREFIX = "rcpo_jax-checkpoint-"


def holds_run(path: str) -> bool:
    """Whether `path` is a run directory (it holds a run's config)."""
    return os.path.exists(os.path.join(path, CONFIG_FILE))


class ConfigMismatchError(ValueError):
    """A run directory holds a run of another config."""


class CheckpointError(RuntimeError):
    """No checkpoint of a run directory could be read."""


class CheckpointWarning(UserWarning):
    """A checkpoint could not be read; an older one was used."""


class UnfinishedRunWarning(UserWarning):
    """A run directory's newest checkpoint was read before its run ended (`load`, `load_run`)."""


def warn_unfinished(path: str, update: int, total: int, what: str, stacklevel: int) -> None:
    """The UnfinishedRunWarning of `load` ("the policy") and `load_run` ("the parameters")."""
    warnings.warn(
        f"{path}: its run has not finished; this is {what} of its newest checkpoint, after "
        f"{update} of {total} updates (resume the run to finish it)",
        UnfinishedRunWarning,
        stacklevel=stacklevel,
    )


def _describe(config: Config, axes: dict | None) -> dict[str, Any]:
    return {"config": config.to_dict(), "axes": axes}


def _declared_defaults(names: set[str]) -> dict[str, Any]:
    """The Config's declared defaults of `names`, as `Config.to_dict` writes them."""
    declared = Config().to_dict()
    return {name: declared[name] for name in names if name in declared}


def config_differences(saved: dict[str, Any], current: dict[str, Any]) -> list[str]:
    """Field-by-field differences between two `_describe` dicts, as readable lines."""
    lines = []
    saved_cfg, current_cfg = saved["config"], current["config"]
    # A field the saved run's version did not have yet ran as its default (a field is added
    # with the default that keeps the old behaviour), so such a run resumes.
    saved_cfg = {**_declared_defaults(set(current_cfg) - set(saved_cfg)), **saved_cfg}
    for name in sorted(set(saved_cfg) | set(current_cfg)):
        if saved_cfg.get(name) != current_cfg.get(name):
            lines.append(f"{name}: saved {saved_cfg.get(name)!r}, now {current_cfg.get(name)!r}")
    if saved.get("axes") != current.get("axes"):
        lines.append(f"sweep axes: saved {saved.get('axes')!r}, now {current.get('axes')!r}")
    return lines


def _extension(saved: dict[str, Any], current: dict[str, Any]) -> str | None:
    """Why `current` may continue `saved` with a larger total_timesteps, or None if it may."""
    old, new = saved["config"], current["config"]
    if new["total_timesteps"] < old["total_timesteps"]:
        return "total_timesteps can grow on resume, not shrink"
    if old.get("anneal_lr"):
        return (
            "total_timesteps cannot change on resume with anneal_lr=True: the learning-rate "
            "schedule of the updates already run depends on it (a run meant to be extended "
            "starts with anneal_lr=False, --no-anneal-lr)"
        )
    axis = (saved.get("axes") or {}).get("lagrange_lr_final", [])
    finals = [old.get("lagrange_lr_final", 1.0), *axis]  # a number or one per constraint each
    if any(np.any(np.asarray(v, dtype=float) != 1.0) for v in finals):
        return (
            "total_timesteps cannot change on resume with lagrange_lr_final other than 1: the "
            "multiplier rate's schedule of the updates already run depends on it (a run meant "
            "to be extended keeps lagrange_lr_final=1)"
        )
    return None


def _write_json(path: str, data: Any) -> None:
    """Write JSON atomically (a temporary file renamed into place)."""
    with open(path + ".tmp", "w") as f:
        jsonio.dump(data, f, indent=1)
    os.replace(path + ".tmp", path)


def to_host(tree: Any) -> Any:
    """Fetch a (possibly multi-host sharded) pytree to numpy on every process."""
    if jax.process_count() > 1:
        from jax.experimental import multihost_utils

        return multihost_utils.process_allgather(tree, tiled=True)
    return jax.tree.map(np.asarray, tree)


def read_saved(path: str) -> dict[str, Any]:
    """The config and sweep axes saved in run directory `path` (its `config.json`)."""
    config_path = os.path.join(path, CONFIG_FILE)
    try:
        with open(config_path) as f:
            saved = jsonio.load(f)
        saved["config"]
    except (json.JSONDecodeError, KeyError, TypeError) as err:
        raise CheckpointError(
            f"run_dir: {config_path} cannot be read ({err}); the run's config is lost, "
            "so it cannot be resumed: start a new run directory"
        ) from None
    return saved


def checkpoint_path(path: str, update: int) -> str:
    """The folder of run directory `path`'s checkpoint after `update` updates."""
    return os.path.join(path, "checkpoints", f"update_{update:08d}")


def checkpoint_updates(path: str) -> list[int]:
    """Update counts of the complete checkpoints in run directory `path`, oldest first (a
    `.tmp` one being written is not complete); read only."""
    folder = os.path.join(path, "checkpoints")
    if not os.path.isdir(folder):
        return []
    found = []
    for name in os.listdir(folder):
        stem, _, number = name.partition("_")
        if stem == "update" and number.isdigit():
            found.append(int(number))
    return sorted(found)


def resolve(config: Config, path: str | None, resume: bool) -> Config:
    """`config.resolved()`, except that `mjx_impl="auto"` resuming the run in `path` keeps
    the implementation that run trained on (its config.json): "auto" leaves the choice to
    the library, and the run has made it. A Warp run resumed where warp-lang is missing then
    says what to install, as an explicit "warp" does."""
    if config.mjx_impl == "auto" and resume and path:
        try:
            saved = read_saved(path)["config"].get("mjx_impl")
        except (OSError, CheckpointError):  # no run there yet, or its own error comes later
            saved = None
        if saved in ("jax", "warp"):
            return config.replace(mjx_impl=saved)
    return config.resolved()


def check_run_dir(path: str, config: Config, axes: dict | None, *, resume: bool) -> None:
    """What `RunDir(path, config, axes, resume=resume)` would refuse, raised the same way,
    with nothing created or written (the CLI checks before it prints anything)."""
    _check(os.path.abspath(path), _describe(resolve(config, path, resume), axes), resume)


def _check(path: str, description: dict, resume: bool) -> tuple[bool, int | None]:
    """RunDir's refusals for the absolute `path`; (whether it holds files already, the
    total_timesteps a resumed run extends from, or None)."""
    if os.path.exists(path) and not os.path.isdir(path):
        raise FileExistsError(f"run_dir: {path} exists and is not a directory")
    check_new_path("run_dir", path, overwrite=True)  # its parents: rcpo_jax.paths
    occupied = os.path.isdir(path) and bool(os.listdir(path))
    if occupied and not os.path.exists(os.path.join(path, CONFIG_FILE)):
        raise FileExistsError(
            f"run_dir: {path} is not empty and holds no {CONFIG_FILE}: it is not a "
            "run directory, so nothing there is touched; choose a new or empty directory"
        )
    if occupied and not resume:
        raise FileExistsError(
            f"run_dir: {path} already holds a run; pass resume=True (--resume) to "
            "continue it, or choose a new directory (nothing is overwritten)"
        )
    if not occupied:
        return False, None
    saved = read_saved(path)
    diffs = config_differences(saved, description)
    if diffs and all(d.startswith("total_timesteps:") for d in diffs):
        why = _extension(saved, description)
        if why:
            raise ConfigMismatchError(f"run_dir: {path}: {why}")
        return True, saved["config"]["total_timesteps"]
    if diffs:
        raise ConfigMismatchError(
            f"run_dir: {path} holds a run of another config; fields that differ: "
            + "; ".join(diffs)
            + " (only total_timesteps may change on resume, to extend a finished run)"
        )
    return True, None


def _read_checkpoint(
    path: str, update: int, abstract_state: Any
) -> tuple[Any, dict[str, np.ndarray]]:
    """(state, metrics) of the checkpoint folder `path` of `update`, checked against
    `abstract_state`'s leaves; ValueError saying what is wrong with it. Reads only."""
    for name in ("manifest.json", "state.npz", "metrics.npz"):
        if not os.path.exists(os.path.join(path, name)):
            raise ValueError(f"its {name} is missing")
    try:
        with open(os.path.join(path, "manifest.json")) as f:
            manifest = jsonio.load(f)
        if not isinstance(manifest, dict):
            raise ValueError
    except ValueError:
        raise ValueError("its manifest.json is not valid JSON (truncated or garbled)") from None
    if manifest.get("format") != FORMAT or manifest.get("update") != update:
        raise ValueError(f"manifest says {manifest.get('format')!r}, update "
                         f"{manifest.get('update')!r}")  # fmt: skip
    targets, treedef = jax.tree.flatten(abstract_state)
    expected = [[list(t.shape), str(np.dtype(t.dtype))] for t in targets]
    if manifest["leaves"] != expected:
        raise ValueError("its arrays do not match this run's state (shapes or dtypes)")
    arrays, metrics = {}, {}
    for name, out in (("state.npz", arrays), ("metrics.npz", metrics)):
        try:  # allow_pickle stays off: a garbled archive is damage, not a pickle to trust
            with open(os.path.join(path, name), "rb") as f, np.load(f) as data:
                out.update({k: data[k] for k in data.files})
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, zlib.error):
            raise ValueError(
                f"its {name} is not a complete NumPy archive (truncated or garbled)"
            ) from None
    arrays = [arrays.get(f"arr_{i}") for i in range(len(targets))]
    if any(a is None for a in arrays):
        raise ValueError("its state.npz lacks arrays of this run's state")
    leaves = [jax.device_put(a, t.sharding) for a, t in zip(arrays, targets, strict=True)]
    return jax.tree.unflatten(treedef, leaves), metrics


def _reason(err: BaseException) -> str:
    """The first line of an error's message (its type's name when it has none)."""
    return str(err).splitlines()[0] if str(err) else type(err).__name__


def _newest_readable(
    path: str, abstract_of: Any
) -> tuple[tuple[int, Any, dict[str, np.ndarray]] | None, list[tuple[str, str]]]:
    """Newest first, the first checkpoint of run directory `path` that reads against
    `abstract_of(folder)`: ((update, state, metrics), or None when none does, and the
    (folder, reason) of each newer one that did not). Reads only."""
    failures = []
    for update in reversed(checkpoint_updates(path)):
        folder = checkpoint_path(path, update)
        try:
            state, metrics = _read_checkpoint(folder, update, abstract_of(folder))
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, zlib.error) as err:
            failures.append((folder, _reason(err)))
            continue
        return (update, state, metrics), failures
    return None, failures


def _warn_fallback(failures: list[tuple[str, str]], then: str, stacklevel: int = 4) -> None:
    """One CheckpointWarning per unreadable newer checkpoint, once an older one has been
    read: said only when there is something to fall back to."""
    for folder, reason in failures:
        warnings.warn(
            f"checkpoint {folder} cannot be read ({reason}); {then}", CheckpointWarning,
            stacklevel=stacklevel,
        )  # fmt: skip


def _listed(failures: list[tuple[str, str]]) -> str:
    return "; ".join(f"{folder}: {reason}" for folder, reason in failures)


class RunDir:
    """Owns one run directory; see the module docstring for the layout."""

    def __init__(
        self,
        path: str,
        config: Config,
        axes: dict | None,
        *,
        resume: bool,
        tensorboard: bool = False,
    ):
        self.path = os.path.abspath(path)
        # mjx_impl "auto" as the run has it (a resumed run's own; else this machine's)
        self.description = _describe(resolve(config, self.path, resume), axes)
        config_path = os.path.join(self.path, CONFIG_FILE)
        occupied, self.extended_from = _check(self.path, self.description, resume)
        if self.extended_from is not None:
            _write_json(config_path, {**self.description, "extended_from": self.extended_from})
        if not occupied:
            os.makedirs(self.path, exist_ok=True)
            with open(config_path, "x") as f:
                jsonio.dump(self.description, f, indent=1)
        self.checkpoint_dir = os.path.join(self.path, "checkpoints")
        self.writer = None
        if tensorboard:
            from tensorboardX import SummaryWriter

            self.writer = SummaryWriter(os.path.join(self.path, "tensorboard"))

    # Checkpoints -------------------------------------------------------------------------

    def checkpoints(self) -> list[int]:
        """Update counts of the complete checkpoints, oldest first."""
        return checkpoint_updates(self.path)

    def _state_path(self, update: int) -> str:
        return checkpoint_path(self.path, update)

    def save(self, update: int, state: Any, metrics: dict[str, np.ndarray]) -> None:
        """Checkpoint the whole training state and the metrics so far; keep the newest two."""
        leaves = jax.tree.leaves(to_host(state))
        if jax.process_index() != 0:
            return
        final = self._state_path(update)
        tmp = final + ".tmp"
        shutil.rmtree(tmp, ignore_errors=True)
        os.makedirs(tmp)
        np.savez(os.path.join(tmp, "state.npz"), *leaves)
        np.savez(os.path.join(tmp, "metrics.npz"), **metrics)
        manifest = {
            "format": FORMAT,
            "update": update,
            "leaves": [[list(x.shape), str(x.dtype)] for x in leaves],
        }
        _write_json(os.path.join(tmp, "manifest.json"), manifest)
        if os.path.exists(final):  # a resumed run re-saving the update it resumed from
            shutil.rmtree(final)
        os.replace(tmp, final)
        for old in self.checkpoints()[:-KEEP_CHECKPOINTS]:
            shutil.rmtree(self._state_path(old), ignore_errors=True)

    def restore(self, abstract_state: Any) -> tuple[int, Any, dict[str, np.ndarray]] | None:
        """(update, state, metrics) of the newest readable checkpoint, or None when there is none.

        An unreadable checkpoint is reported (a CheckpointWarning naming it) and the one
        before it is tried; CheckpointError when checkpoints exist but none can be read.
        """
        updates = self.checkpoints()
        if updates:
            self._check_format(updates[-1])
        found, failures = _newest_readable(self.path, lambda folder: abstract_state)
        if found:
            _warn_fallback(failures, f"resuming from update {found[0]}")
            if failures:
                self._discard_after(found[0])
            return found
        if failures:
            raise CheckpointError(
                f"run_dir: no checkpoint of {self.path} can be read ({_listed(failures)}); "
                "the files were damaged after they were written (a full disk, an interrupted "
                "copy). The config and log are intact: restore the checkpoints folder from a "
                f"backup, or move {self.checkpoint_dir} aside and resume to train again from "
                "update 0 in this directory, or start a new run directory"
            )
        return None

    def _check_format(self, update: int) -> None:
        """CheckpointError, touching nothing, when the checkpoint is another version's format."""
        try:
            with open(os.path.join(self._state_path(update), "manifest.json")) as f:
                written = jsonio.load(f).get("format")
        except (OSError, ValueError, AttributeError):
            return  # unreadable: restore's fallback reports it
        if isinstance(written, str) and written.startswith(_FORMAT_PREFIX) and written != FORMAT:
            raise CheckpointError(
                f"run_dir: the checkpoints of {self.path} are format {written!r}, written by "
                f"another rcpo_jax version (this one reads {FORMAT!r}); nothing was changed: "
                "resume with the version that wrote them, or start a new run directory"
            )

    def _discard_after(self, update: int) -> None:
        """Move unreadable checkpoints newer than `update` aside (kept, never deleted)."""
        for newer in (u for u in self.checkpoints() if u > update):
            path = self._state_path(newer)
            os.replace(path, path + ".unreadable")

    # Logs --------------------------------------------------------------------------------

    def truncate_log(self, updates: int) -> None:
        """Drop logged lines past `updates` (written after the checkpoint a resume starts from)."""
        path = os.path.join(self.path, METRICS_FILE)
        if not os.path.exists(path):
            return
        with open(path) as f:
            lines = [line for line in f if line.strip()]
        if len(lines) <= updates:  # nothing past it: the log is left untouched
            return
        with open(path + ".tmp", "w") as f:
            f.writelines(lines[:updates])
        os.replace(path + ".tmp", path)

    def log(self, metrics: dict[str, np.ndarray]) -> None:
        """Append one JSON line per update of a chunk (`[members, updates]` arrays)."""
        names = sorted(metrics)
        updates = metrics[names[0]].shape[1]
        with open(os.path.join(self.path, METRICS_FILE), "a") as f:
            for u in range(updates):
                row = {k: np.asarray(metrics[k][:, u]).tolist() for k in names}
                f.write(jsonio.dumps(row) + "\n")
        if self.writer is not None:
            for u in range(updates):
                step = int(metrics["timesteps"][0, u])
                for k in names:
                    for i, v in enumerate(np.asarray(metrics[k][:, u], np.float64)):
                        self.writer.add_scalar(f"{k}/member_{i}", v, step)
            self.writer.flush()

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


def read_log(path: str) -> dict[str, np.ndarray]:
    """Metrics of a run directory's log as `[members, updates]` arrays."""
    log_path = os.path.join(path, METRICS_FILE)
    if not os.path.exists(log_path):
        raise FileNotFoundError(f"run_dir: {path} holds no {METRICS_FILE} (not a run directory?)")
    with open(log_path) as f:
        rows = [jsonio.loads(line) for line in f if line.strip()]
    if not rows:
        raise ValueError(f"run_dir: {log_path} is empty (the run logged no update yet)")
    return {k: jsonio.as_array([r[k] for r in rows]).T for k in rows[0]}


def read_newest_state(path: str) -> tuple[Config, dict | None, int | None, Any]:
    """(config, axes, update, TrainState) of run directory `path` and its newest readable
    checkpoint: the state after `update` updates, as `train` (no member axis) or `sweep`
    (the members, the run's padding dropped) would hold it; update and state None when it
    has no checkpoint yet. Reads only: nothing is moved or written (`RunDir.restore`, for a
    resume, may move damaged ones aside). CheckpointError when checkpoints exist and none
    can be read."""
    from rcpo_jax.compiling import state_shapes

    saved = read_saved(path)
    config, axes = Config.from_dict(saved["config"]), saved["axes"]
    members = len(next(iter(axes.values()))) if axes else 1

    def abstract_of(folder: str) -> Any:  # padded to: the first leaf's leading axis
        with open(os.path.join(folder, "manifest.json")) as f:
            manifest = jsonio.load(f)
        try:
            padded = manifest["leaves"][0][0][0]
        except (IndexError, TypeError, KeyError):
            raise ValueError("its manifest.json lists no state arrays") from None
        return state_shapes(config, padded, jax.devices()[:1])

    found, failures = _newest_readable(path, abstract_of)
    if found:
        _warn_fallback(failures, f"reading update {found[0]} instead")
        state = take_members(found[1], slice(0, members) if axes else 0)
        return config, axes, found[0], state
    if failures:
        raise CheckpointError(f"run_dir: no checkpoint of {path} can be read ({_listed(failures)})")
    return config, axes, None, None
