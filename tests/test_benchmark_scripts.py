"""The reproduction scripts run end to end (tiny budgets), so they never rot."""

import glob
import json
import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.mark.timeout(300)
def test_reproduce_cartpole_writes_json_and_figures(tmp_path):
    cmd = [
        sys.executable,
        "-m",
        "benchmarks.reproduce_cartpole",
        "--seeds",
        "1",
        "--set",
        "total_timesteps=4096",
        "--eval-episodes",
        "2",
        "--out",
        str(tmp_path),
    ]
    env = {**os.environ, "JAX_PLATFORMS": "cpu"}
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=280, env=env, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    (path,) = glob.glob(str(tmp_path / "reproduce_cartpole-*.json"))
    data = json.load(open(path))
    assert len(data["final"]) == 6 and data["device"]["platform"] == "cpu"
    assert {"jax", "python"} <= set(data["versions"])
    assert len(data["curves"]["lagrange_multiplier"]) == 6
    assert os.path.exists(path.replace(".json", ".png"))
    assert os.path.exists(path.replace(".json", "-lambda.png"))
