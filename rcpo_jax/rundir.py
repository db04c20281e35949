"""A run directory: config, metrics log (JSON lines, optional TensorBoard) and orbax checkpoints.

Layout:
    run_dir/config.json          the Config and sweep axes the run was started with
    run_dir/metrics.jsonl        one line per update: every metric, a list over members
    run_dir/tensorboard/         event files, when asked for
    run_dir/checkpoints/update_N/          orbax checkpoint of the whole TrainState
    run_dir/checkpoints/update_N.metrics.npz  the metrics of updates 1..N
Nothing here is ever overwritten silently: an existing run directory is resumed or refused.
"""

from __future__ import annotations

import json
import os
import shutil
from typing import Any

import jax
import numpy as np

from rcpo_jax.config import Config
from rcpo_jax.result import Result

CONFIG_FILE = "config.json"
METRICS_FILE = "metrics.jsonl"
KEEP_CHECKPOINTS = 2


class ConfigMismatchError(ValueError):
    """A run directory holds a run of another config."""


def _describe(config: Config, axes: dict | None) -> dict[str, Any]:
    return {"config": config.to_dict(), "axes": axes}


def config_differences(saved: dict[str, Any], current: dict[str, Any]) -> list[str]:
    """Field-by-field differences between two `_describe` dicts, as readable lines."""
    lines = []
    saved_cfg, current_cfg = saved["config"], current["config"]
    for name in sorted(set(saved_cfg) | set(current_cfg)):
        if saved_cfg.get(name) != current_cfg.get(name):
            lines.append(f"{name}: saved {saved_cfg.get(name)!r}, now {current_cfg.get(name)!r}")
    if saved.get("axes") != current.get("axes"):
        lines.append(f"sweep axes: saved {saved.get('axes')!r}, now {current.get('axes')!r}")
    return lines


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
        self.description = _describe(config, axes)
        config_path = os.path.join(self.path, CONFIG_FILE)
        occupied = os.path.isdir(self.path) and bool(os.listdir(self.path))
        if os.path.exists(self.path) and not os.path.isdir(self.path):
            raise FileExistsError(f"run_dir: {self.path} exists and is not a directory")
        if occupied and not resume:
            raise FileExistsError(
                f"run_dir: {self.path} already holds a run; pass resume=True (--resume) to "
                "continue it, or choose a new directory (nothing is overwritten)"
            )
        if occupied:
            if not os.path.exists(config_path):
                raise FileExistsError(
                    f"run_dir: {self.path} is not empty and holds no {CONFIG_FILE}; "
                    "it is not a run directory, so nothing there is touched"
                )
            with open(config_path) as f:
                saved = json.load(f)
            diffs = config_differences(saved, self.description)
            if diffs:
                raise ConfigMismatchError(
                    f"run_dir: {self.path} holds a run of another config; fields that differ: "
                    + "; ".join(diffs)
                )
        else:
            os.makedirs(self.path, exist_ok=True)
            with open(config_path, "x") as f:
                json.dump(self.description, f, indent=1)
        self.checkpoint_dir = os.path.join(self.path, "checkpoints")
        self.writer = None
        if tensorboard:
            from tensorboardX import SummaryWriter

            self.writer = SummaryWriter(os.path.join(self.path, "tensorboard"))

    # Checkpoints -------------------------------------------------------------------------

    def checkpoints(self) -> list[int]:
        """Update counts of the complete checkpoints, oldest first."""
        if not os.path.isdir(self.checkpoint_dir):
            return []
        found = []
        for name in os.listdir(self.checkpoint_dir):
            if name.startswith("update_") and not name.endswith(".npz"):
                update = int(name.split("_")[1])
                if os.path.exists(self._metrics_path(update)):
                    found.append(update)
        return sorted(found)

    def _state_path(self, update: int) -> str:
        return os.path.join(self.checkpoint_dir, f"update_{update:08d}")

    def _metrics_path(self, update: int) -> str:
        return self._state_path(update) + ".metrics.npz"

    def save(self, update: int, state: Any, metrics: dict[str, np.ndarray]) -> None:
        """Checkpoint the whole training state and the metrics so far; keep the newest two."""
        import orbax.checkpoint as ocp

        os.makedirs(self.checkpoint_dir, exist_ok=True)
        checkpointer = ocp.StandardCheckpointer()
        checkpointer.save(self._state_path(update), state)
        checkpointer.wait_until_finished()
        # The metrics file is written last: a checkpoint counts only once it exists.
        tmp = self._metrics_path(update) + ".tmp.npz"
        np.savez(tmp, **metrics)
        os.replace(tmp, self._metrics_path(update))
        for old in self.checkpoints()[:-KEEP_CHECKPOINTS]:
            shutil.rmtree(self._state_path(old), ignore_errors=True)
            os.remove(self._metrics_path(old))

    def restore(self, abstract_state: Any) -> tuple[int, Any, dict[str, np.ndarray]] | None:
        """(update, state, metrics) of the newest checkpoint, or None when there is none."""
        import orbax.checkpoint as ocp

        updates = self.checkpoints()
        if not updates:
            return None
        update = updates[-1]
        state = ocp.StandardCheckpointer().restore(self._state_path(update), abstract_state)
        with np.load(self._metrics_path(update)) as data:
            metrics = {k: data[k] for k in data.files}
        return update, state, metrics

    # Logs --------------------------------------------------------------------------------

    def truncate_log(self, updates: int) -> None:
        """Drop logged lines past `updates` (written after the checkpoint a resume starts from)."""
        path = os.path.join(self.path, METRICS_FILE)
        if not os.path.exists(path):
            return
        with open(path) as f:
            lines = [line for line in f if line.strip()]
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
                f.write(json.dumps(row, allow_nan=True) + "\n")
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
    with open(os.path.join(path, METRICS_FILE)) as f:
        rows = [json.loads(line) for line in f if line.strip()]
    return {k: np.asarray([r[k] for r in rows]).T for k in rows[0]}


def load_run(path: str) -> Result:
    """A Result from a run directory's log and config (no parameters: see run_dir/policy)."""
    with open(os.path.join(path, CONFIG_FILE)) as f:
        saved = json.load(f)
    config, axes = Config.from_dict(saved["config"]), saved["axes"]
    metrics = read_log(path)
    params: dict = {}
    if not axes:
        metrics = {k: v[0] for k, v in metrics.items()}
    return Result(
        config=config,
        metrics=metrics,
        params=params,
        axes=axes,
        compile_seconds=float("nan"),
        run_seconds=float("nan"),
    )


def abstract(tree: Any) -> Any:
    """Shapes, dtypes and shardings of a pytree, as orbax's restore target."""
    return jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=x.sharding), tree)
