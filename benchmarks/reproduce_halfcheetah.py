"""The seed's HalfCheetah figure as one vmapped program: fixed lambda against RCPO, 3+ seeds each.

    python -m benchmarks.reproduce_halfcheetah --preset halfcheetah-fast   # GPU, minutes
    python -m benchmarks.reproduce_halfcheetah --table benchmarks/results/<file>.json

Members: fixed lambda in {0, 1e-5, 0.1, 1, 10, 100} (lagrange_lr = 0) and RCPO (lambda learned
from 0) at each of `--rcpo-lr`, times `--seeds` seeds, all in one `sweep` call. Writes the JSON
(every member's curves and evaluation, config, device, versions, wall and compile time), the
figure (return, average torque and lambda against timesteps, a band over seeds, the limit
dashed) and prints the markdown table per member group.
"""

from __future__ import annotations

from benchmarks.common import reproduce_main, sweep_parser

FIXED_LAMBDAS = (0.0, 1e-5, 0.1, 1.0, 10.0, 100.0)


def parser():
    """The flags (`common.sweep_parser`) with this script's preset and RCPO rates."""
    return sweep_parser(__doc__.splitlines()[0], "halfcheetah-fast", (0.02, 0.1))


if __name__ == "__main__":
    reproduce_main("halfcheetah", parser(), FIXED_LAMBDAS)
