"""A sweep sharded over 4 (forced) CPU devices equals the unsharded one; an uneven count pads."""

import json
import subprocess
import sys
import textwrap

import pytest
from isolation import child_env

# Each device runs the program on its share of the members, so the unsharded program with the
# same members per device (the same batched kernel) is the exact reference: every metric of
# every update and the final parameters are compared bitwise, over the whole run. (Against
# one device holding all members, another batch size, the kernels' rounding differs in the
# last bits and RL compounds it over updates: DESIGN.md.)
SCRIPT = textwrap.dedent(
    """
    import json, os
    # the suite's XLA flags kept (conftest: optimisation level 1, 45 s -> 29 s here)
    flags = os.environ.get("XLA_FLAGS", "")
    os.environ["XLA_FLAGS"] = f"{flags} --xla_force_host_platform_device_count=4".strip()
    os.environ["JAX_PLATFORMS"] = "cpu"
    import jax, numpy as np, rcpo_jax
    from rcpo_jax.compiling import member_sharding

    assert jax.device_count() == 4
    config = rcpo_jax.Config(total_timesteps=8 * 32 * 6, num_envs=8, num_steps=32)
    out = {}
    # 5 does not divide 4: padded to 8, two a device, so that device 2 holds a member and a
    # pad and device 3 pads only, the two cases padding has (one program each way)
    for members in (5,):
        axes = dict(seed=list(range(members)),
                    lagrange_init=[0.5 * i for i in range(members)],
                    lagrange_lr=[0.02 if i % 2 else 0.0 for i in range(members)])
        sharded = rcpo_jax.sweep(config, **axes)  # default: all local devices
        row = {"shape": list(sharded.metrics["episode_return"].shape),
               "state_members": int(jax.tree.leaves(sharded.state)[0].shape[0]),
               "differ": [], "compared": 0}
        per = -(-members // 4)  # members on each device
        for start in range(0, members, per):
            # a device's members, filled to `per` by another seed where the runner pads: the
            # same batch (sweep refuses two equal members; a member's result does not depend
            # on another's values, only on the batch's size)
            real = min(per, members - start)
            part = {k: v[start:start + real] + v[start + real - 1:start + real] * (per - real)
                    for k, v in axes.items()}
            part["seed"] = part["seed"][:real] + [100 + i for i in range(per - real)]
            local = rcpo_jax.sweep(config, devices=jax.devices()[:1], **part)
            for k, values in local.metrics.items():
                row["compared"] += 1
                if not np.array_equal(sharded.metrics[k][start:start + real], values[:real],
                                      equal_nan=values.dtype.kind == "f"):
                    row["differ"].append([start, k])
            mine = jax.tree.map(lambda x: np.asarray(x)[start:start + real], sharded.params)
            for a, b in zip(jax.tree.leaves(mine), jax.tree.leaves(local.params)):
                row["compared"] += 1
                if not np.array_equal(a, np.asarray(b)[:real]):
                    row["differ"].append([start, "params"])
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
    env = child_env()
    proc = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=540, env=env,
        cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    line = [x for x in proc.stdout.splitlines() if x.startswith("RESULT ")][-1]
    out = json.loads(line[len("RESULT ") :])
    assert out["spec"] in ("P('members',)", "PartitionSpec('members',)")
    for members in ("5",):
        row = out[members]
        assert row["shape"] == [int(members), 6]
        assert row["state_members"] == int(members)
        assert row["compared"] > 3 * 20 and row["differ"] == [], (members, row)
