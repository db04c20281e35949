"""A sweep sharded over 4 (forced) CPU devices equals the unsharded one; uneven counts pad."""

import json
import os
import subprocess
import sys
import textwrap

import pytest

SCRIPT = textwrap.dedent(
    """
    import json, os
    os.environ["XLA_FLAGS"] = "--xla_force_host_platform_device_count=4"
    os.environ["JAX_PLATFORMS"] = "cpu"
    import jax, numpy as np, rcpo_jax
    from rcpo_jax.compiling import member_sharding

    assert jax.device_count() == 4
    config = rcpo_jax.Config(total_timesteps=8 * 32 * 6, num_envs=8, num_steps=32)
    out = {}
    for members in (3, 6):  # neither divides 4: padded to 4 (one per device) and 8 (two)
        axes = dict(seed=list(range(members)),
                    lagrange_init=[0.5 * i for i in range(members)],
                    lagrange_lr=[0.02 if i % 2 else 0.0 for i in range(members)])
        sharded = rcpo_jax.sweep(config, **axes)  # default: all local devices
        single = rcpo_jax.sweep(config, devices=jax.devices()[:1], **axes)
        row = {"shape": list(sharded.metrics["episode_return"].shape),
               "state_members": int(jax.tree.leaves(sharded.state)[0].shape[0])}
        for k in ("episode_return", "episode_length", "policy_loss", "lagrange_multiplier"):
            a, b = sharded.metrics[k], single.metrics[k]
            a, b = a[:, :3], b[:, :3]
            row[k + "_nan_equal"] = bool(np.array_equal(np.isnan(a), np.isnan(b)))
            both = np.isfinite(a) & np.isfinite(b)
            row[k] = float(np.max(np.abs(a - b)[both])) if both.any() else 0.0
        fixed = [i for i in range(members) if axes["lagrange_lr"][i] == 0.0]
        row["fixed_exact"] = bool(
            np.array_equal(sharded.metrics["lagrange_multiplier"][fixed],
                           single.metrics["lagrange_multiplier"][fixed]))
        out[members] = row
    sharding = member_sharding(jax.devices())
    out["spec"] = str(sharding.spec)
    print("RESULT " + json.dumps(out))
    """
)


@pytest.mark.timeout(600)
def test_sharded_sweep_equals_unsharded(tmp_path):
    script = tmp_path / "shard.py"
    script.write_text(SCRIPT)
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    proc = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=540, env=env
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    line = [x for x in proc.stdout.splitlines() if x.startswith("RESULT ")][-1]
    out = json.loads(line[len("RESULT ") :])
    assert out["spec"] in ("P('members',)", "PartitionSpec('members',)")
    for members in ("3", "6"):
        row = out[members]
        assert row["shape"] == [int(members), 6]
        assert row["state_members"] == int(members)
        assert row["fixed_exact"]
        for k in ("episode_return", "episode_length", "policy_loss", "lagrange_multiplier"):
            assert row[k] <= 1e-4, (members, k, row[k])
            assert row[k + "_nan_equal"], (members, k)
