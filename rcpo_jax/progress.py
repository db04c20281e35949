"""Progress display of a run: a printed table (one row per chunk) or a tqdm bar."""

from __future__ import annotations

import sys

import numpy as np

STYLES = ("table", "bar")


def format_range(values: np.ndarray, fmt: str) -> str:
    """`lo..hi` over members (one value when they agree), '-' when none is finite.

    Per-constraint values (`[members, num_costs]`) give one range per constraint, ' | '-joined.
    """
    values = np.asarray(values, np.float64)
    if values.ndim == 2:
        return " | ".join(format_range(values[:, i], fmt) for i in range(values.shape[1]))
    if not np.isfinite(values).any():
        return "-"
    lo, hi = np.nanmin(values), np.nanmax(values)
    return format(lo, fmt) if lo == hi else f"{format(lo, fmt)}..{format(hi, fmt)}"


class ProgressTable:
    """One printed row per chunk: steps (per member), steps/s (all members together), the
    latest finished episodes' return and cost per step (the seed's C of those episodes), the
    constraint estimate C that the multiplier compares with the limit (after every rollout with
    `constraint_estimate="rollout"`, '-' where the chunk's last update had none), and lambda."""

    def __init__(self, total: int, members: int, initial: int = 0, stream=None):
        self.stream = stream or sys.stdout
        self.total = total
        who = f"{members} members (min..max)" if members > 1 else "1 member"
        rate = "; steps/s counts all members together" if members > 1 else ""
        print(f"training {who}, {total:,} steps each (whole rollouts){rate}", file=self.stream)
        if initial:
            print(f"resumed at {initial:,} steps", file=self.stream)
        head = (
            f"{'steps':>12} {'%':>4} {'steps/s':>9} {'return':>17} {'ep. cost/step':>19} "
            f"{'C':>19} {'lambda':>19}"
        )
        print(head, file=self.stream, flush=True)

    def update(self, timesteps: int, steps_per_second: float, last: dict[str, np.ndarray]):
        print(
            f"{timesteps:>12,} {100 * timesteps / self.total:>4.0f} {steps_per_second:>9,.0f} "
            f"{format_range(last['episode_return'], '.1f'):>17} "
            f"{format_range(last['episode_cost'], '.4g'):>19} "
            f"{format_range(last['constraint'], '.4g'):>19} "
            f"{format_range(last['lagrange_multiplier'], '.4g'):>19}",
            file=self.stream,
            flush=True,
        )

    def close(self) -> None:
        pass


class ProgressBar:
    """A tqdm bar over environment steps, with the latest return, cost and lambda (ranges)."""

    def __init__(self, total: int, members: int, initial: int = 0):
        from tqdm.auto import tqdm

        self.bar = tqdm(
            total=total,
            initial=initial,
            unit="step",
            unit_scale=True,
            dynamic_ncols=True,
            desc=f"{members} member{'s' if members > 1 else ''}",
        )
        self.done = initial

    def update(self, timesteps: int, steps_per_second: float, last: dict[str, np.ndarray]):
        self.bar.update(timesteps - self.done)
        self.done = timesteps
        self.bar.set_postfix_str(
            f"return {format_range(last['episode_return'], '.1f')} "
            f"cost/step {format_range(last['episode_cost'], '.4g')} "
            f"C {format_range(last['constraint'], '.4g')} "
            f"lambda {format_range(last['lagrange_multiplier'], '.3g')}"
        )

    def close(self) -> None:
        self.bar.close()


def make(style: str, total: int, members: int, initial: int = 0):
    """A progress display: `style` 'table' or 'bar'; `initial` steps already done (resume)."""
    return {"table": ProgressTable, "bar": ProgressBar}[style](total, members, initial=initial)
