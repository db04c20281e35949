"""The seed's CartPole example as one vmapped sweep: fixed lambda against RCPO (cost = cart x).

    python -m benchmarks.reproduce_cartpole                 # CPU, about half a minute
    python -m benchmarks.reproduce_cartpole --table benchmarks/results/<file>.json

Members: fixed lambda in {0, 1, 10, 100, 1e6} (lagrange_lr = 0) and RCPO (lambda learned
from 0) at each of `--rcpo-lr`, times `--seeds` seeds, all in one `sweep` call. Writes the JSON
(every member's curves and evaluation, config, device, versions, wall and compile time), the
figure (return, x-position and lambda against timesteps, a band over seeds, the limit
dashed) and prints the markdown table per member group.
"""

from __future__ import annotations

from benchmarks.common import reproduce_main, sweep_parser

FIXED_LAMBDAS = (0.0, 1.0, 10.0, 100.0, 1e6)


def parser():
    """The flags (`common.sweep_parser`) with this script's preset and RCPO rates."""
    return sweep_parser(__doc__.splitlines()[0], "cartpole-seed", (0.05,))


if __name__ == "__main__":
    reproduce_main("cartpole", parser(), FIXED_LAMBDAS)
