"""How fast is it? Side by side, one process, one device: raw MJX, rcpo_jax, Brax PPO, the peer.

    python -m benchmarks.throughput [--sections cartpole halfcheetah brax velocity]
        [--members 1 8 32 128] [--envs-per-member 256] [--updates 4]
        [--cartpole-members 1 8 64]

- halfcheetah: for each sweep size M, raw MJX steps/s of this library's `halfcheetah` env at
  the same total batch (M x envs per member, random actions, lax.scan, no learning), flat
  and in the sweep's [M, envs] layout (for M = 1 the two are the same program), then
  rcpo_jax training steps/s of an M-member sweep (`halfcheetah-fast` settings).
- brax: `brax.training.agents.ppo.train` on Brax's `halfcheetah` (MJX backend; another env
  of Brax's with `--brax-env`, e.g. `hopper_velocity` against Brax's `hopper`) with the total
  env count, rollout length, epochs, minibatches and networks of the first sweep size above
  one member (default 8 x 256 = 2048 envs), against our sweep of that total batch and our
  single run with that many envs. brax 0.14.2 calls `jax.device_put_replicated`, which
  jax 0.11 removed: on one device a shim that stacks a leading axis of 1 stands in for it.
- cartpole: rcpo_jax's CartPole defaults as sweeps of `--cartpole-members` members, and
  beside them (where gymnax is installed) the PureJaxRL-style peer in peer_ppo.py on gymnax
  CartPole-v1, same env count, steps, epochs, minibatches and network.
- cartpole_extras: CartPole at equal work, the peer with each of rcpo_jax's extras switched
  on alone and all together (`peer_ppo.EXTRAS`), beside rcpo_jax (not run by default).
- env_sizes: the halfcheetah section's sizes for each env of `--velocity-names` (raw MJX
  and training at `halfcheetah-fast`'s learner sizes with that env, `--members` x
  `--envs-per-member`); not run by default.
- velocity: for each env of the Safety-Gymnasium velocity suite, raw MJX steps/s and
  rcpo_jax training steps/s of its `<env>-velocity-fast` preset, all at one size
  (`--velocity-envs` x `--velocity-steps`); not run by default (`--sections velocity`).

Every number: compile apart (the Result's AOT compile, or the first timed block for Brax and
the peer), one warm-up chunk, then the median of `--repeats` timed chunks (rcpo_jax's timed
through `rcpo_jax.sweep`'s `on_chunk`, see `common.sweep_rate`). The JSON is written after
every section. Sections are the functions in `SECTIONS` (name -> fn(args) -> rows); a new
one is a function and an entry there, its flags added in `parser()`.
"""

from __future__ import annotations

import argparse
import functools
import time

import jax
import jax.numpy as jnp

import rcpo_jax
from benchmarks.common import rewrite, sweep_rate, table, timed
from rcpo_jax.presets import ENV_DEFAULTS


def raw_env_sps(
    env_name: str, num_envs: int, num_steps: int, repeats: int, members: int = 1
) -> dict:
    """Env steps/s of `members` x `num_envs` vmapped envs over a `num_steps` lax.scan.

    Random actions (uniform in [-1, 1]). With `members` > 1 the batch has a sweep's shape, a
    vmap over members of a vmap over envs ([members, num_envs]); with 1 it is flat.
    """
    env = rcpo_jax.envs.make(env_name)
    shape = (members, num_envs) if members > 1 else (num_envs,)
    step = jax.vmap(env.step)
    reset = jax.vmap(env.reset)
    if members > 1:
        step, reset = jax.vmap(step), jax.vmap(reset)

    @jax.jit
    def roll(timestep, key):
        def body(ts, k):
            if env.discrete:
                a = jax.random.randint(k, shape, 0, env.action_size)
            else:
                a = jax.random.uniform(k, (*shape, env.action_size), minval=-1, maxval=1)
            return step(ts, a), None

        return jax.lax.scan(body, timestep, jax.random.split(key, num_steps))[0]

    keys = jax.random.split(jax.random.PRNGKey(0), members * num_envs).reshape(*shape, -1)
    ts = jax.jit(reset)(keys)
    start = time.perf_counter()
    compiled_roll = roll.lower(ts, jax.random.PRNGKey(1)).compile()
    compile_s = time.perf_counter() - start
    ts, warmup_s = timed(lambda: compiled_roll(ts, jax.random.PRNGKey(1)))
    times = []
    for i in range(repeats):
        ts, dt = timed(lambda t=ts, i=i: compiled_roll(t, jax.random.PRNGKey(2 + i)))
        times.append(dt)
    seconds = sorted(times)[len(times) // 2]
    return {
        "compile_s": compile_s,
        "steps_per_s": members * num_envs * num_steps / seconds,
        "ms_per_step": 1e3 * seconds / num_steps,
    }


def sizes_rows(env_name: str, base: rcpo_jax.Config, args, progress=None) -> list[dict]:
    """For each sweep size M of `--members`: raw MJX steps/s of `env_name` at M x envs (flat,
    and in the sweep's [M, envs] layout), and training steps/s of an M-member sweep of `base`.
    With `--raw-layout sweep` the flat program is not made (its fields are None: one compile
    fewer per size, where device time is short). `progress(rows)`, when given, gets the rows
    so far after each size, so that a run cut short keeps the sizes it finished."""
    rows = []
    for m in args.members:
        batch = m * base.num_envs
        steps = base.num_steps * args.updates
        # The envs in the sweep's layout ([m, envs] by two vmaps, as training steps them).
        nested = raw_env_sps(env_name, base.num_envs, steps, args.repeats, m)
        if m == 1:
            raw = nested  # one member's layout is the flat one
        elif args.raw_layout == "both":
            raw = raw_env_sps(env_name, batch, steps, args.repeats)
        else:
            raw = dict.fromkeys(("steps_per_s", "ms_per_step", "compile_s"))
        ours = sweep_rate(base, m, args.updates, args.repeats)
        rows.append(
            {
                "what": f"{env_name} sweep {m} x {base.num_envs} envs",
                "env": env_name,
                "mjx_impl": base.resolved().mjx_impl,  # training's (raw: the env's, "jax")
                "members": m,
                "total_envs": batch,
                "raw_mjx_sps": raw["steps_per_s"],
                "raw_ms_per_step": raw["ms_per_step"],
                "raw_compile_s": raw["compile_s"],
                "raw_sweep_shape_compile_s": nested["compile_s"],
                "raw_mjx_sweep_shape_sps": nested["steps_per_s"],
                "train_sps": ours["steps_per_s"],
                "train_compile_s": ours["compile_s"],
                "train_over_raw": raw["steps_per_s"] and ours["steps_per_s"] / raw["steps_per_s"],
                "train_over_raw_sweep_shape": ours["steps_per_s"] / nested["steps_per_s"],
            }
        )
        print(table(rows[-1:], list(rows[-1])), flush=True)
        if progress:
            progress(rows)
    one = rows[0]["train_sps"] if rows[0]["members"] == 1 else None
    for row in rows:
        row["scaling_vs_1_member"] = one and row["train_sps"] / one
    return rows


def halfcheetah_section(args, progress=None) -> list[dict]:
    return sizes_rows(
        "halfcheetah", _sizes_config("halfcheetah", args.envs_per_member), args, progress
    )


def env_sizes_section(args, progress=None) -> list[dict]:
    """`sizes_rows` for each env of `--velocity-names` (issue 28: every env's rate at
    1/8/32/128 members), training at the halfcheetah section's sizes (`halfcheetah-fast`: 16
    steps per update, 10 epochs of 8 minibatches) with the env and its velocity limit swapped
    in, so that the envs' rates compare with each other, with HalfCheetah's and with Brax's.
    Not the velocity presets' 640-step, 320-minibatch updates: at 256 envs per member those
    made one Hopper chunk 2,560 steps and the section ran past 560 s on an H200 before its
    second sweep size (2026-12-22)."""
    rows = []
    for name in args.velocity_names:
        done = list(rows)  # the envs before this one, kept beside its sizes so far
        step = progress and (lambda these, done=done: progress([*done, *these]))
        rows += sizes_rows(name, _sizes_config(name, args.envs_per_member), args, step)
    return rows


def velocity_section(args, progress=None) -> list[dict]:
    """Raw MJX and training steps/s of each velocity-suite env, at one size for all.

    Raw: `--velocity-envs` envs, random actions, `--velocity-steps` steps per timed chunk.
    Training: the env's `<env>-velocity-fast` preset (halfcheetah's too) resized to
    `--velocity-envs` envs x `--velocity-steps` steps per rollout, `--updates` per chunk.
    """
    rows = []
    num_envs, num_steps = args.velocity_envs, args.velocity_steps
    for name in args.velocity_names:
        env = rcpo_jax.envs.make(name)
        raw = raw_env_sps(name, num_envs, num_steps, args.repeats)
        preset = name.replace("_velocity", "-velocity-fast")
        config = rcpo_jax.Config.preset(
            preset,
            num_envs=num_envs,
            num_steps=num_steps,
            num_minibatches=min(rcpo_jax.Config.preset(preset).num_minibatches, 8),
            mjx_impl="jax",  # the raw loop's implementation (mjx_warp times Warp)
        )
        ours = sweep_rate(config, 1, args.updates, args.repeats)
        rows.append(
            {
                "what": f"{name} {num_envs} envs",
                "env": name,
                "obs_size": env.observation_size,
                "action_size": env.action_size,
                "num_envs": num_envs,
                "raw_mjx_sps": raw["steps_per_s"],
                "raw_ms_per_step": raw["ms_per_step"],
                "raw_compile_s": raw["compile_s"],
                "train_preset": preset,
                "train_sps": ours["steps_per_s"],
                "train_compile_s": ours["compile_s"],
                "train_over_raw": ours["steps_per_s"] / raw["steps_per_s"],
            }
        )
        print(table(rows[-1:], list(rows[-1])), flush=True)
    return rows


def _brax_shim() -> None:
    if not hasattr(jax, "device_put_replicated"):

        def device_put_replicated(x, devices):
            if len(devices) != 1:
                raise NotImplementedError("this shim covers one device only")
            return jax.device_put(jax.tree.map(lambda a: jnp.asarray(a)[None], x), devices[0])

        jax.device_put_replicated = device_put_replicated


# Brax's env of the same name for each env of this library that has one (Brax's own MJCF,
# not Gymnasium's: its halfcheetah has 5 colliding geoms where Gymnasium's has 8).
BRAX_ENVS = {
    "halfcheetah": "halfcheetah",
    "hopper_velocity": "hopper",
    "walker2d_velocity": "walker2d",
    "ant_velocity": "ant",
    "humanoid_velocity": "humanoid",
}


def _sizes_config(env_name: str, num_envs: int) -> rcpo_jax.Config:
    """`halfcheetah-fast`'s learner sizes with `env_name` and the limit of its own preset
    swapped in, the config every env's rate is measured at. On MJX's JAX implementation,
    the raw loop's and Brax's (the default "auto" is Warp on a GPU with warp-lang;
    `mjx_warp` times the two implementations against each other)."""
    own = rcpo_jax.Config.preset(ENV_DEFAULTS[env_name])
    fields = rcpo_jax.Config.preset("halfcheetah-fast").to_dict()  # every field by name: on
    # purpose, so no warning that the env runs on another env's preset
    fields.update(env=env_name, cost_limit=own.cost_limit, num_envs=num_envs, mjx_impl="jax")
    return rcpo_jax.Config.from_dict(fields)


def brax_section(args, total_envs: int) -> list[dict]:
    """Brax PPO at `total_envs` on `--brax-env`'s Brax counterpart, and rcpo_jax single run
    and sweep of that env at the same total batch."""
    _brax_shim()
    from brax import envs as brax_envs
    from brax.training.agents.ppo import networks as ppo_networks
    from brax.training.agents.ppo import train as ppo

    cfg = _sizes_config(args.brax_env, args.envs_per_member)
    steps_per_update = total_envs * cfg.num_steps
    updates_per_epoch = args.updates
    # brax compiles its training epoch on the first two calls (seen on the CPU: 17 s each, then
    # 0.5 s), so epochs 1-2 count as compile and the rest are timed.
    num_evals = 3 + args.repeats
    stamps = []

    def progress(step, metrics):
        stamps.append((time.perf_counter(), step))

    env = brax_envs.get_environment(BRAX_ENVS[args.brax_env], backend="mjx")
    network_factory = functools.partial(
        ppo_networks.make_ppo_networks,
        policy_hidden_layer_sizes=cfg.hidden_sizes,
        value_hidden_layer_sizes=cfg.hidden_sizes,
        activation=jax.nn.relu,
    )
    start = time.perf_counter()
    ppo.train(
        environment=env,
        num_timesteps=(num_evals - 1) * updates_per_epoch * steps_per_update,
        num_evals=num_evals,
        run_evals=False,
        episode_length=1000,
        num_envs=total_envs,
        unroll_length=cfg.num_steps,
        batch_size=total_envs // cfg.num_minibatches,
        num_minibatches=cfg.num_minibatches,
        num_updates_per_batch=cfg.update_epochs,
        learning_rate=cfg.actor_lr,
        entropy_cost=cfg.ent_coef,
        discounting=cfg.gamma,
        gae_lambda=cfg.gae_lambda,
        clipping_epsilon=cfg.clip_eps,
        max_grad_norm=cfg.max_grad_norm,
        normalize_observations=True,
        network_factory=network_factory,
        progress_fn=progress,
        seed=0,
    )
    (t_first, s_first), (t_last, s_last) = stamps[1], stamps[-1]
    brax_sps = (s_last - s_first) / (t_last - t_first)
    rows = [
        {
            "what": f"brax ppo {BRAX_ENVS[args.brax_env]} {total_envs} envs",
            "total_envs": total_envs,
            "train_sps": brax_sps,
            "compile_s": t_first - start,
        }
    ]
    impl = cfg.resolved().mjx_impl  # what "auto" chose here, recorded in this library's rows
    single = sweep_rate(cfg.replace(num_envs=total_envs), 1, args.updates, args.repeats)
    rows.append(
        {
            "what": f"rcpo_jax {args.brax_env} single run {total_envs} envs",
            "total_envs": total_envs,
            "train_sps": single["steps_per_s"],
            "compile_s": single["compile_s"],
            "mjx_impl": impl,
        }
    )
    members = total_envs // cfg.num_envs
    swept = sweep_rate(cfg, members, args.updates, args.repeats)
    rows.append(
        {
            "what": f"rcpo_jax {args.brax_env} sweep {members} x {cfg.num_envs} envs",
            "total_envs": total_envs,
            "train_sps": swept["steps_per_s"],
            "compile_s": swept["compile_s"],
            "mjx_impl": impl,
        }
    )
    for row in rows:
        row["vs_brax"] = row["train_sps"] / brax_sps
    return rows


def _peer():
    """peer_ppo, or None where gymnax (the peer's env) is not installed."""
    try:
        import gymnax  # noqa: F401

        from benchmarks import peer_ppo
    except ModuleNotFoundError:
        return None
    return peer_ppo


CARTPOLE = rcpo_jax.Config(total_timesteps=8 * 128 * 1000)  # the library's CartPole defaults


def peer_rate(peer_ppo, members: int, updates: int, repeats: int, extras=()) -> dict:
    """Steps/s (all members together) and compile time of the peer as a vmap over seeds."""
    train = peer_ppo.make_train(total_timesteps=updates * CARTPOLE.batch_size, extras=extras)
    keys = jax.random.split(jax.random.PRNGKey(0), members)
    start = time.perf_counter()
    compiled = jax.jit(jax.vmap(train)).lower(keys).compile()
    compile_s = time.perf_counter() - start
    call = functools.partial(compiled, keys)
    timed(call)  # warm-up
    times = sorted(timed(call)[1] for _ in range(repeats))
    return {"sps": members * updates * CARTPOLE.batch_size / times[len(times) // 2],
            "compile_s": compile_s}  # fmt: skip


def ppo_lag_velocity_section(args, progress=None) -> list[dict]:
    """This library's PPO-Lag on the velocity table's HalfCheetah, one run, at the sizes
    `crax_velocity` matches CRAX to (`halfcheetah-velocity-fast`: 256 envs x 16 steps, 10
    epochs of 8 minibatches, lagrange_lr 0.005): steps/s, compile, and the time to 1e7 steps
    they make (compile + 1e7 / rate). `crax_velocity --beside` runs it after CRAX's run, in
    this library's environment, for the ratio on one card (issue 28)."""
    from benchmarks.velocity_table import rows  # the table's own PPO-Lag row

    row = rows(lagrange_lr=0.005, pid_kp=0.0)["PPO-Lag"]
    config = rcpo_jax.Config.preset("halfcheetah-velocity-fast").replace(**row)
    ours = sweep_rate(config, 1, args.updates, args.repeats)
    return [
        {
            "what": "rcpo_jax PPO-Lag, halfcheetah_velocity, 1 run",
            "mjx_impl": config.resolved().mjx_impl,  # the default: Warp where it is faster
            "num_envs": config.num_envs,
            "num_steps": config.num_steps,
            "steps_per_s": ours["steps_per_s"],
            "compile_s": ours["compile_s"],
            "time_to_1e7_s": ours["compile_s"] + 1e7 / ours["steps_per_s"],
        }
    ]


def cartpole_section(args, progress=None) -> list[dict]:
    """rcpo_jax's CartPole sweeps, and the PureJaxRL-style peer beside them (gymnax's env)."""
    peer_ppo = _peer()
    rows = []
    updates = args.cartpole_updates
    for members in args.cartpole_members:
        ours = sweep_rate(CARTPOLE, members, updates, args.repeats)
        row = {
            "what": f"cartpole {members} member(s)",
            "members": members,
            "rcpo_jax_sps": ours["steps_per_s"],
            "rcpo_jax_compile_s": ours["compile_s"],
        }
        if peer_ppo is None:
            row["peer"] = "gymnax is not installed (the peer's env)"
        else:
            peer = peer_rate(peer_ppo, members, updates, args.repeats)
            row["peer_sps"], row["peer_compile_s"] = peer["sps"], peer["compile_s"]
            row["ratio"] = row["rcpo_jax_sps"] / row["peer_sps"]
        rows.append(row)
    one = rows[0]["rcpo_jax_sps"] / rows[0]["members"]
    for row in rows:
        row["rcpo_jax_sps_per_member_vs_1"] = row["rcpo_jax_sps"] / row["members"] / one
    return rows


def cartpole_extras_section(args, progress=None) -> list[dict]:
    """CartPole at equal work: the peer bare, with each of rcpo_jax's extras alone
    (`peer_ppo.EXTRAS`) and with all of them, beside rcpo_jax, per member count.

    `vs_bare` is a row's rate over the bare peer's (an extra's cost is 1 - vs_bare);
    rcpo_jax's `vs_all_extras` is the equal-work ratio. The variants run interleaved
    within a member count, so that a change in the machine's load touches all of them.
    """
    peer_ppo = _peer()
    if peer_ppo is None:
        raise SystemExit("cartpole_extras: needs gymnax (the peer's env): pip install gymnax")
    variants = [("peer bare", ()), *((f"peer + {e}", (e,)) for e in peer_ppo.EXTRAS),
                ("peer + all extras", peer_ppo.EXTRAS)]  # fmt: skip
    rows = []
    for members in args.cartpole_members:
        group = []
        for what, extras in variants:
            rate = peer_rate(peer_ppo, members, args.cartpole_updates, args.repeats, extras)
            group.append({"what": what, "members": members, "extras": list(extras),
                          "sps": rate["sps"], "compile_s": rate["compile_s"]})  # fmt: skip
        ours = sweep_rate(CARTPOLE, members, args.cartpole_updates, args.repeats)
        group.append({"what": "rcpo_jax", "members": members, "extras": list(peer_ppo.EXTRAS),
                      "sps": ours["steps_per_s"], "compile_s": ours["compile_s"]})  # fmt: skip
        bare, full = group[0]["sps"], group[-2]["sps"]
        for row in group:
            row["vs_bare"] = row["sps"] / bare
        group[-1]["vs_all_extras"] = group[-1]["sps"] / full
        rows += group
    return rows


SECTIONS = {
    "cartpole": cartpole_section,
    "halfcheetah": halfcheetah_section,
    "brax": lambda args, progress=None: brax_section(
        args, args.brax_envs or 8 * args.envs_per_member
    ),
    "velocity": velocity_section,
    "env_sizes": env_sizes_section,
    "cartpole_extras": cartpole_extras_section,
    "ppo_lag_velocity": ppo_lag_velocity_section,
}
DEFAULT_SECTIONS = ["cartpole", "halfcheetah", "brax"]


def rates_figure(paths: list[str], png: str, overwrite: bool = False) -> str:
    """Training and raw MJX steps/s against total envs, one line pair per env, from the
    sizes sections (env_sizes, halfcheetah) of throughput JSONs of one card (issue 28: every
    env's rate). Raw is MJX in the sweep's layout, as training steps it."""
    import json

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rcpo_jax.paths import prepare_new_path

    by_env: dict[str, dict[int, dict]] = {}
    cards = set()
    for path in paths:
        with open(path) as f:
            data = json.load(f)
        cards.add(data["device"]["device_kind"])
        for section in ("env_sizes", "halfcheetah"):
            for row in data["results"].get(section, []):
                by_env.setdefault(row["env"], {})[row["total_envs"]] = row
    if len(cards) != 1:
        raise ValueError(f"the JSONs come from {len(cards)} devices ({sorted(cards)}): one only")
    if not by_env:
        raise ValueError("no env_sizes or halfcheetah rows in these JSONs")
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for i, (env, sizes) in enumerate(sorted(by_env.items())):
        envs = sorted(sizes)
        colour = plt.cm.tab10(i % 10)
        ax.plot(envs, [sizes[n]["train_sps"] for n in envs], "o-", color=colour,
                label=f"{env}, training")  # fmt: skip
        ax.plot(envs, [sizes[n]["raw_mjx_sweep_shape_sps"] for n in envs], "x--",
                color=colour, label=f"{env}, raw MJX")  # fmt: skip
    ax.set_xscale("log", base=2)
    ax.set_yscale("log")
    ax.set_xlabel("total envs (members x 256)")
    ax.set_ylabel("env steps per second")
    ax.set_title(f"Every env's rate, {cards.pop()}", fontsize=10)
    ax.legend(fontsize=7)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    prepare_new_path("--figure", png, overwrite=overwrite)
    fig.savefig(png, dpi=130)
    plt.close(fig)
    return png


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sections", nargs="+", default=DEFAULT_SECTIONS, choices=list(SECTIONS))
    p.add_argument("--members", type=int, nargs="+", default=[1, 8, 32, 128])
    p.add_argument("--envs-per-member", type=int, default=256)
    p.add_argument(
        "--raw-layout", choices=("both", "sweep"), default="both",
        help="the sizes sections' raw MJX: flat and in the sweep's layout, or the latter only",
    )  # fmt: skip
    p.add_argument("--updates", type=int, default=4, help="updates per timed chunk")
    p.add_argument("--cartpole-updates", type=int, default=50)
    p.add_argument("--cartpole-members", type=int, nargs="+", default=[1, 8])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--brax-envs", type=int, default=None, help="default: 8 x envs/member")
    p.add_argument(
        "--brax-env", default="halfcheetah", choices=list(BRAX_ENVS),
        help="the brax section's env (this library's name; Brax's own model of the same name)",
    )  # fmt: skip
    p.add_argument("--velocity-names", nargs="+", default=list(rcpo_jax.envs.VELOCITY_SUITE))
    p.add_argument("--velocity-envs", type=int, default=32)
    p.add_argument("--velocity-steps", type=int, default=64)
    p.add_argument("--out", default=None)
    p.add_argument(
        "--figure", default=None, metavar="PNG",
        help="draw every env's rate from the --from JSONs (one card) and exit",
    )  # fmt: skip
    p.add_argument("--from", dest="sources", nargs="+", default=None, metavar="JSON")
    p.add_argument("--overwrite", action="store_true", help="--figure may replace its file")
    return p


def main() -> None:
    args = parser().parse_args()
    if bool(args.figure) != bool(args.sources):
        raise SystemExit("--figure and --from: give both (the PNG and the JSONs it draws)")
    if args.figure:
        try:
            print(f"wrote {rates_figure(args.sources, args.figure, args.overwrite)}")
        except (OSError, ValueError, KeyError) as e:
            raise SystemExit(f"--figure: {e}") from None
        return
    results, path = {}, None

    def save(partial: dict) -> None:
        # After every section and every sweep size of the sizes sections (common.rewrite);
        # `sections_done` names the finished ones.
        nonlocal path
        payload = {"args": vars(args), "sections_done": list(results), "results": partial}
        path = rewrite("throughput", payload, args.out, path)

    for name in args.sections:
        results[name] = SECTIONS[name](args, lambda rows, n=name: save({**results, n: rows}))
        print(f"\n[{name}]\n{table(results[name], list(results[name][0]))}", flush=True)
        save(results)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
