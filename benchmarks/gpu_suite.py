"""Everything the GPU should measure, in one call: sections in priority order, JSON as each ends.

    python -m benchmarks.gpu_suite --out $OUT [--budget-seconds 540] [--toy] [--only NAME ...]
    python -m benchmarks.gpu_suite --check   # every section's command line, nothing compiled

Sections (each a subprocess with a time limit, so one that hangs or is cut short leaves
the JSON of those before it; each writes its own JSON into `--out` as it finishes):
  0. velocity_lag, velocity_penalized, velocity_deployed: the Safety-Gymnasium velocity
     table (`velocity_table`, 3 seeds, 1e7 steps per member), its cost-critic rows (PPO-Lag,
     PID-Lag), its penalized rows (PPO, RCPO), each one sweep, evaluated on MJX and MuJoCo C,
     then RCPO with the limit on the deployed policy (RCPO-deployed);
  1. seed_figure: the seed's HalfCheetah figure, `reproduce_halfcheetah --preset
     halfcheetah-fast` (6 fixed lambdas + RCPO at 2 lrs, 3 seeds: 24 members, 1M steps each)
     with its PNGs;
  2. throughput: raw MJX, this library at 1/8/32/128 members, Brax PPO at a matched batch,
     CartPole against the PureJaxRL-style peer;
  3. cartpole_extras: CartPole at equal work (the peer with each of this library's extras,
     `throughput --sections cartpole_extras`); compile_time: the HalfCheetah program's
     compile time, cold and from the persistent cache;
  4. profile_fine: HalfCheetah's lambda profile near the torque limit (issue 26:
     `lambda_profile --preset halfcheetah-fast`, fixed lambdas 0.1 to 0.3 in steps of 0.02,
     RCPO at lr 0.02 and 0.1 and PID (K_i 0.02, K_p 0.2) in the same program, PPO-Lag at lr
     0.02 as a second one; 3 seeds, 1M steps each: 42 + 3 members, both cost measures);
  5. profile_pid: the fine profile's lambdas with PID gains about the best so far (K_i
     0.05 K_p 1): K_i 0.03 K_p 1, K_i 0.05 K_p 1 K_d 1, K_i 0.05 K_p 0.5, 3 seeds;
     profile: the coarse profile (lambdas 0 to 10, RCPO at lr 0.02, 3 seeds, 1M steps);
  6. learning_fast: plain PPO `halfcheetah-fast`, 3 seeds, 5M steps (only if time is left);
  7. velocity_focops, velocity_cup, velocity_cpo, velocity_trpolag, velocity_pcpo,
     velocity_p3o, velocity_pposaute, velocity_cppopid: one ALGORITHMS row of the velocity
     table each (3 seeds, 1e7 steps), one per call (`--only`);
  8. rates_hopper, rates_walker2d, rates_swimmer, rates_ant, rates_humanoid: each velocity
     env's raw MJX and training rates at 1/8/32/128 members (`throughput --sections
     env_sizes`, at halfcheetah-fast's learner sizes), one env per call, its JSON written
     after each size; rates_hopper_128: Hopper's 128-member size alone;
  9. brax_hopper, brax_walker2d, brax_ant, brax_humanoid: Brax PPO on Brax's env of that
     name beside this library's single run and 8-member sweep at the same 2,048 envs
     (`throughput --sections brax --brax-env`), one env per call;
  10. crax: CRAX's PPO-Lag on its velocity HalfCheetah beside this library's PPO-Lag at the
     matched sizes (`crax_velocity --site /tmp/site-crax --beside`), CRAX's wheels installed
     into that folder first;
  11. warp_halfcheetah, warp_ant, warp_humanoid: MJX's Warp implementation against its JAX
     one (`mjx_warp`: raw stepping, parity with MuJoCo C, training with mjx_impl "jax" and
     "warp"), one env per call; warp-lang must be installed first
     (`scripts/warp-parts.sh` says how it travels).
A section starts only if its estimated minimum fits the budget left, and runs for at most its
share of the budget (shares scaled up when the sections asked for with `--only` claim less
than the whole) plus what the section before it left unused of its own; the summary says
what ran, how long it took and what was skipped.

Sections whose script checkpoints (`RESUMABLE`) train into `--runs`/<section> (a folder under
the system's temp directory by default): the same call again on the same warm machine resumes
a section that was cut short, instead of training it from the start.

`--toy` runs every section through its script end to end on CartPole at CPU-test size (the
scripts' table, JSON, figure and archive paths; the envs' own programs are the library
tests'). `--check` parses every section's device command line and its toy one with the
script's own parser and builds the Config each starts from (preset, `--set` fields, steps,
rows), compiling nothing: a typo or a bad value shows on the CPU, not in device time.
"""

from __future__ import annotations

import argparse
import contextlib
import glob
import importlib
import io
import json
import os
import shlex
import shutil
import subprocess
import sys
import tarfile
import tempfile
import time

from benchmarks.common import preset_config, table

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TINY = "--set total_timesteps=2048 --set num_envs=16 --set update_epochs=1 --set num_minibatches=2"
TOY = f"--preset cartpole-seed --seeds 1 --eval-episodes 1 {TINY}"  # every toy line's start
# Issue 26's fine profile: 11 fixed lambdas about the torque limit's and the learned rules
# (PID: K_i as RCPO's slower rate, K_p = 10 K_i as the velocity table's PID-Lag, no K_d).
FINE_LAMBDAS = " ".join(f"{0.1 + 0.02 * i:.2f}" for i in range(11))
FINE_RULES = "--rcpo-lr 0.02 0.1 --pid 0.02 0.2 0 --ppo-lag-lr 0.02"
# name: (module and arguments, the --toy ones (None: no toy), seconds it needs at least,
# share of the budget it may use), in priority order.
SECTIONS = {
    # 6 members x 1e7 steps trained at 183k steps/s on an H100 (2026-12-15): 330 s plus
    # compile and evaluation; at 166k steps/s (2026-12-21) 362 s of training and 29 s of
    # evaluation, and a call with 480 s was cut short after training: ask for it alone with
    # about 575 s. Cut short, it resumes from its checkpoint on the same warm machine (RUNS).
    "velocity_lag": (
        "velocity_table --rows PPO-Lag PID-Lag --steps 10000000",
        f"velocity_table {TOY} --rows PPO-Lag --steps 2048 --no-mujoco",
        400, 0.5,
    ),
    "velocity_penalized": ("velocity_table --rows PPO RCPO --steps 10000000", None, 400, 0.5),
    # The training policy holds the limit at about 22 per 1000 steps while its deterministic
    # policy crosses about 7 times (2026-12-21, H100/H200): bind the deployed policy instead,
    # at twice the simulation per update (3 members, about as much as velocity_penalized's 6).
    "velocity_deployed": (
        "velocity_table --rows RCPO-deployed --steps 10000000", None, 400, 0.5,
    ),
    "seed_figure": (
        "reproduce_halfcheetah --preset halfcheetah-fast",
        f"reproduce_halfcheetah {TOY} --rcpo-lr 0.1",
        180, 0.5,
    ),
    "throughput": (
        "throughput",
        "throughput --sections cartpole --repeats 1 --cartpole-updates 2 --cartpole-members 1",
        120, 0.3,
    ),
    # issue 28's CartPole at equal work: 7 small programs per member count (1 and 8)
    "cartpole_extras": ("throughput --sections cartpole_extras", None, 60, 0.15),
    "compile_time": (
        "compile_cache --preset halfcheetah-fast",
        "compile_cache --preset cartpole-seed --set total_timesteps=4096",
        60, 0.1,
    ),
    # The seed figure's 24 members x 1M steps took 78 s of wall on an H100 (20.7 s compile,
    # 49.8 s training, 16.7 s evaluation); here 42 members, then 3 PPO-Lag members in a
    # second program (its own compile): about 200 s predicted.
    "profile_fine": (
        f"lambda_profile --preset halfcheetah-fast --lambdas {FINE_LAMBDAS} {FINE_RULES}",
        # 3 fixed lambdas and 4 rules: 7 members, seed_figure's toy program (compiled once)
        f"lambda_profile {TOY} --lambdas 0.1 0.2 0.3 {FINE_RULES}"
        " --rule lagrange_lr=0.05,pid_kp=1,pid_delta_p_ema_alpha=0",
        240, 0.6,
    ),
    # Issue 26's next measurement, about the 3-seed best so far (K_i 0.05 K_p 1: 95.5% of
    # the front on an H100, NOTES 66; K_i 0.1 came nearer the limit but off the front): a
    # smaller K_i, a derivative term against the overshoot, a smaller K_p, on the fine grid,
    # 3 seeds, 1M steps (130 s of wall on an H100 for the last gains, 2026-12-22).
    "profile_pid": (
        f"lambda_profile --preset halfcheetah-fast --lambdas {FINE_LAMBDAS}"
        " --pid 0.03 1 0 --pid 0.05 1 1 --pid 0.05 0.5 0",
        None, 240, 0.6,
    ),
    # Issue 26, the estimate's smoothing: the proportional term reads an EMA of the error
    # (factor 0.95, OmniSafe's: about 20 updates of lag in a 245-update run) though the
    # rollout estimate averages 4,096 steps; the best rule so far (K_i 0.05 K_p 1) beside the
    # same gains with no smoothing and with 0.8, K_p 3 and K_i 0.1 with none, 3 seeds.
    "profile_ema": (
        f"lambda_profile --preset halfcheetah-fast --lambdas {FINE_LAMBDAS} --pid 0.05 1 0"
        " --rule lagrange_lr=0.05,pid_kp=1,pid_delta_p_ema_alpha=0"
        " --rule lagrange_lr=0.05,pid_kp=1,pid_delta_p_ema_alpha=0.8"
        " --rule lagrange_lr=0.05,pid_kp=3,pid_delta_p_ema_alpha=0"
        " --rule lagrange_lr=0.1,pid_kp=3,pid_delta_p_ema_alpha=0",
        None, 240, 0.6,
    ),
    # Issue 26, the multiplier rate's schedule (lagrange_lr_final): the best rule so far
    # (K_i 0.05 K_p 1, no smoothing: 95.9% and 95.3% of the front on an H100, 2026-12-23)
    # beside a rate that falls to 0 from 0.1 and from 0.2, one that grows from 0.02 to 0.1,
    # and RCPO's rate alone falling from 0.1; 3 seeds, fine front (152 s for 48 members).
    "profile_schedule": (
        f"lambda_profile --preset halfcheetah-fast --lambdas {FINE_LAMBDAS}"
        " --rule lagrange_lr=0.05,pid_kp=1,pid_delta_p_ema_alpha=0"
        " --rule lagrange_lr=0.1,lagrange_lr_final=0,pid_kp=1,pid_delta_p_ema_alpha=0"
        " --rule lagrange_lr=0.02,lagrange_lr_final=5,pid_kp=1,pid_delta_p_ema_alpha=0"
        " --rule lagrange_lr=0.2,lagrange_lr_final=0,pid_kp=1,pid_delta_p_ema_alpha=0"
        " --rule lagrange_lr=0.1,lagrange_lr_final=0",
        None, 240, 0.6,
    ),
    # The growing rate came nearest (0.02 to 0.1: 98.6% of the front at the limit on an H200,
    # 2026-12-23): again in another program, beside rates growing 0.02 to 0.2 and 0.01 to
    # 0.1, 0.03 to 0.09, and RCPO's rate alone growing 0.02 to 0.1.
    "profile_rise": (
        f"lambda_profile --preset halfcheetah-fast --lambdas {FINE_LAMBDAS}"
        " --rule lagrange_lr=0.02,lagrange_lr_final=5,pid_kp=1,pid_delta_p_ema_alpha=0"
        " --rule lagrange_lr=0.02,lagrange_lr_final=10,pid_kp=1,pid_delta_p_ema_alpha=0"
        " --rule lagrange_lr=0.01,lagrange_lr_final=10,pid_kp=1,pid_delta_p_ema_alpha=0"
        " --rule lagrange_lr=0.03,lagrange_lr_final=3,pid_kp=1,pid_delta_p_ema_alpha=0"
        " --rule lagrange_lr=0.02,lagrange_lr_final=5",
        None, 240, 0.6,
    ),
    # The two best growing rates and the constant one with 6 seeds (84 members, 222 s of wall
    # on an H200, 2026-12-23: run directly, as this line).
    "profile_rise_6": (
        f"lambda_profile --preset halfcheetah-fast --lambdas {FINE_LAMBDAS} --seeds 6"
        " --rule lagrange_lr=0.02,lagrange_lr_final=5,pid_kp=1,pid_delta_p_ema_alpha=0"
        " --rule lagrange_lr=0.03,lagrange_lr_final=3,pid_kp=1,pid_delta_p_ema_alpha=0"
        " --rule lagrange_lr=0.05,pid_kp=1,pid_delta_p_ema_alpha=0",
        None, 300, 0.8,
    ),
    # The growing rates with PPO-Lag's cost critic (its critics' targets do not move with
    # lambda): 103% and 101% of the penalized front on the CPU, 1 seed (2026-12-23). The cost
    # critic's own fine front and the rules in one program, 3 seeds (a cost critic per member:
    # somewhat more than profile_rise's 110 s on an H200).
    "profile_lag_rise": (
        f"lambda_profile --preset halfcheetah-fast --set advantage=cost_critic"
        f" --lambdas {FINE_LAMBDAS}"
        " --rule lagrange_lr=0.02,lagrange_lr_final=5,pid_kp=1,pid_delta_p_ema_alpha=0"
        " --rule lagrange_lr=0.03,lagrange_lr_final=3,pid_kp=1,pid_delta_p_ema_alpha=0"
        " --rule lagrange_lr=0.05,pid_kp=1,pid_delta_p_ema_alpha=0 --rule lagrange_lr=0.02",
        None, 240, 0.6,
    ),
    # The same with 6 seeds (the penalized growing rate's 3-seed runs moved 2.9 points between
    # programs, 2026-12-23): the two growing rates, the constant one and PPO-Lag's own rule.
    "profile_lag_rise_6": (
        f"lambda_profile --preset halfcheetah-fast --set advantage=cost_critic"
        f" --lambdas {FINE_LAMBDAS} --seeds 6"
        " --rule lagrange_lr=0.02,lagrange_lr_final=5,pid_kp=1,pid_delta_p_ema_alpha=0"
        " --rule lagrange_lr=0.03,lagrange_lr_final=3,pid_kp=1,pid_delta_p_ema_alpha=0"
        " --rule lagrange_lr=0.05,pid_kp=1,pid_delta_p_ema_alpha=0 --rule lagrange_lr=0.02",
        None, 300, 0.8,
    ),
    "profile": (
        "lambda_profile --preset halfcheetah-fast --lambdas 0 0.1 0.3 1 3 10 --rcpo-lr 0.02",
        None, 150, 0.4,
    ),
    "learning_fast": (
        "learning --preset halfcheetah-fast --seeds 3 --steps 5000000 --no-save-policies",
        None, 180, 1.0,
    ),
    # Issue 25: each algorithm's training throughput relative to PPO's on the velocity
    # table's HalfCheetah as trained (3 members, 9 programs: ~20 s compile each on an H100).
    "algorithm_throughput": (
        "algorithm_throughput --preset halfcheetah-velocity-fast --env halfcheetah_velocity"
        " --members 3 --updates 5 --repeats 3 --rounds 1"
        " --algos PPOLag FOCOPS CUP P3O PPOSaute TRPOLag CPO PCPO",
        None, 240, 0.6,
    ),
    # Issue 27: the algorithm family's HalfCheetah rows, one row (3 seeds, one sweep) per
    # call, the CPU rows at 1M steps taking 13-16 min per member; a trust-region row costs
    # more per update (docs/algorithms-trust-region.md).
    **{
        f"velocity_{row.lower()}": (
            f"velocity_table --rows {row} --steps 10000000", None, 300, 1.0
        )
        for row in ("FOCOPS", "CUP", "CPO", "TRPOLag", "PCPO", "P3O", "PPOSaute", "CPPOPID")
    },
    # Issue 28: every env's rate, raw MJX and training at 1/8/32/128 members of 256 envs,
    # one env per call (HalfCheetah's is the throughput section's). Three programs per size
    # (raw flat, raw in the sweep's layout, training): on a fresh H100 Hopper's 1, 8 and 32
    # took about 400 s of a 407 s call, compiles 21 to 39 s each (2026-12-22), so ask for one
    # env alone with the whole budget; a cut call keeps the sizes it finished. Raw MJX in the
    # sweep's layout only (the flat one is the throughput section's, for HalfCheetah): one
    # compile fewer per size. rates_hopper_128: the size that call did not reach.
    **{
        f"rates_{env.split('_')[0]}": (
            f"throughput --sections env_sizes --raw-layout sweep --velocity-names {env}",
            None, 300, 1.0,
        )
        for env in ("hopper_velocity", "walker2d_velocity", "swimmer_velocity",
                    "ant_velocity", "humanoid_velocity")
    },
    "rates_hopper_128": (
        "throughput --sections env_sizes --raw-layout sweep --velocity-names hopper_velocity"
        " --members 128", None, 150, 1.0,
    ),
    # Ant's 1, 8 and 32 took 480 s of a 480 s call on a fresh H100 (compiles 34 to 46 s raw,
    # 62 to 69 s training), and its 128 alone did not finish in 255 s (2026-12-23): ask for
    # it alone with most of a call (on an H200 it took 258 s, 2026-12-23). Humanoid, heavier
    # still: its 1 and 8 took 497 s on an H200, 403 s of them the four compiles, and 32 alone
    # did not finish in 370 s (2026-12-23), so 32 and 128 get a call each.
    "rates_ant_128": (
        "throughput --sections env_sizes --raw-layout sweep --velocity-names ant_velocity"
        " --members 128", None, 400, 1.0,
    ),
    **{
        f"rates_humanoid_{'_'.join(sizes)}": (
            "throughput --sections env_sizes --raw-layout sweep --velocity-names"
            f" humanoid_velocity --members {' '.join(sizes)}", None, minimum, 1.0,
        )
        for sizes, minimum in ((("1", "8"), 480), (("32",), 500), (("128",), 540))
    },
    # Issue 28: Brax PPO on Brax's env of the same name beside this library's single run and
    # sweep of 8 x 256 at the same total batch (halfcheetah's is the throughput section's).
    **{
        f"brax_{env.split('_')[0]}": (
            f"throughput --sections brax --brax-env {env}", None, 200, 1.0
        )
        for env in ("hopper_velocity", "walker2d_velocity", "ant_velocity", "humanoid_velocity")
    },
    # Issue 28: CRAX's PPO-Lag on its velocity HalfCheetah (MJX) beside this library's PPO-Lag
    # at the matched sizes, one card, one call: steps/s, compile, time to 1e7 steps. CRAX's
    # packages (crax-bench 0.1.0, its mujoco and mujoco-mjx 3.11) in a site folder of their
    # own, beside the one of rcpo_jax's wheels: carry them as wheels and `pip install
    # --target /tmp/site-crax` first (NOTES, GPU twenty-first session, has the command).
    "crax": (
        "crax_velocity --site /tmp/site-crax --seeds 1 --steps 2007040 --beside", None, 240, 1.0
    ),
    # Issue 28: MJX's Warp implementation against its JAX one, raw stepping at 256 and 4096
    # worlds, the parity of both with MuJoCo C, and training (mjx_impl "jax" and "warp") at
    # 1 and 8 members, one env per call. Humanoid: raw stepping at 256 worlds and training at
    # 1 and 8 members (its raw part alone at 4096 ran past 240 s on an H200, 2026-12-22).
    # Needs warp-lang on the machine (not on its image, 2026-12-21: scripts/warp-parts.sh
    # carries it in parts).
    "warp_halfcheetah": ("mjx_warp --envs halfcheetah", None, 240, 1.0),
    "warp_ant": ("mjx_warp --envs ant_velocity", None, 300, 1.0),
    "warp_humanoid": ("mjx_warp --envs humanoid_velocity --batch 256", None, 300, 1.0),
}  # fmt: skip


# The scripts that checkpoint into `--run-dir` and resume from it: under the suite each gets
# RUNS/<section>, so that a section cut short at its budget (after training, say, as
# velocity_lag was on 2026-12-21) loses only what it did since its last checkpoint when the
# same call is made again on the same warm machine.
RESUMABLE = ("velocity_table", "lambda_profile", "learning")
RUNS = os.path.join(tempfile.gettempdir(), "rcpo_jax-gpu-suite-runs")


def sections(out: str, toy: bool, runs: str = RUNS) -> list[tuple[str, list[str], float, float]]:
    """(name, command, seconds it needs at least, share of the budget it may use) by priority."""
    chosen = []
    for name, (full, tiny, minimum, share) in SECTIONS.items():
        line = tiny if toy else full
        if line is not None:
            module, *rest = shlex.split(line)
            if module in RESUMABLE:
                rest += ["--run-dir", os.path.join(os.path.abspath(runs), name)]
            # absolute: the sections run in the project's root, not the caller's folder
            command = [sys.executable, "-m", f"benchmarks.{module}", *rest, "--out",
                       os.path.abspath(out)]  # fmt: skip
            # toy sections are CPU tests: any may use what is left of the budget
            chosen.append((name, command, 20, 1.0) if toy else (name, command, minimum, share))
    return chosen


ARCHIVE = "gpu_suite-results.tar"


def _archive(out: str) -> None:
    """Move every section's JSON and figures into one tar, appended after each section.

    The device returns a few files only (8), and whatever lies under `--out` when a call is
    cut short: the summary, the log and this archive are all there is, at any moment.
    """
    keep = {"gpu_suite.json", "gpu_suite.log", ARCHIVE}
    paths = sorted(p for p in glob.glob(os.path.join(out, "*")) if os.path.basename(p) not in keep)
    with tarfile.open(os.path.join(out, ARCHIVE), "a") as tar:
        for path in paths:
            tar.add(path, arcname=os.path.basename(path))
    for path in paths:
        if os.path.isdir(path):
            shutil.rmtree(path)
        else:
            os.remove(path)


def run_suite(
    out: str, budget: float, toy: bool = False, only: list[str] | None = None, runs: str = RUNS
) -> dict:
    """Run the sections that fit into `budget` seconds; returns and writes the summary."""
    os.makedirs(out, exist_ok=True)
    start = time.perf_counter()
    rows = []
    every = sections(out, toy, runs)
    chosen = [s for s in every if not only or s[0] in only]
    # Shares cap each section's part of the budget; when the sections asked for claim less
    # than all of it (one section alone, say), they are scaled up to use the whole budget.
    scale = max(1.0, 1.0 / sum(s[3] for s in chosen)) if chosen else 1.0
    saved = 0.0  # what the sections before left unused of their shares goes to the next
    for name, command, minimum, share in every:
        cap = min(1.0, share * scale) * budget + saved
        left = min(budget - (time.perf_counter() - start), cap)
        if only and name not in only:
            rows.append({"section": name, "status": "not asked for"})
            continue
        if left < minimum:
            rows.append({"section": name, "status": f"skipped: {left:.0f} s left < {minimum} s"})
            continue
        before = set(glob.glob(os.path.join(out, "*.json")))
        t0 = time.perf_counter()
        log_path = os.path.join(out, "gpu_suite.log")  # one log: the device returns 8 files
        with open(log_path, "a") as log:
            header = f"== {name}: {' '.join(command[1:])} (limit {left:.0f} s)"
            print(header, flush=True)
            print(header, file=log, flush=True)
            try:
                proc = subprocess.run(
                    command, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT, timeout=left
                )
                status = "ok" if proc.returncode == 0 else f"failed (exit {proc.returncode})"
            except subprocess.TimeoutExpired:
                status = "cut short at the budget"
        saved = max(0.0, cap - (time.perf_counter() - t0))
        wrote = sorted(set(glob.glob(os.path.join(out, "*.json"))) - before)
        rows.append(
            {
                "section": name,
                "status": status,
                "seconds": round(time.perf_counter() - t0, 1),
                "json": ", ".join(os.path.basename(p) for p in wrote) or "-",
            }
        )
        if status != "ok":
            with open(log_path) as log:
                print(log.read()[-3000:], flush=True)
        _archive(out)
        summary = {"budget_seconds": budget, "toy": toy, "sections": rows}
        with open(os.path.join(out, "gpu_suite.json"), "w") as f:
            json.dump(summary, f, indent=1)
    summary = {"budget_seconds": budget, "toy": toy, "sections": rows}
    with open(os.path.join(out, "gpu_suite.json"), "w") as f:
        json.dump(summary, f, indent=1)
    print(table(rows, ["section", "status", "seconds", "json"]), flush=True)
    return summary


def check() -> list[str]:
    """Every section's command lines (device and toy) parsed by the script's own `parser()`,
    and the Config each starts from built (the script's `prepare(args)` where it has one, else
    its `preset_config`). Returns the problems found; nothing compiles."""
    problems = []
    for name, (full, tiny, _, _) in SECTIONS.items():
        for kind, line in (("device", full), ("toy", tiny)):
            if line is None:
                continue
            module, *rest = shlex.split(line)
            errors = io.StringIO()
            try:
                script = importlib.import_module(f"benchmarks.{module}")
                with contextlib.redirect_stderr(errors):
                    args = script.parser().parse_args([*rest, "--out", "unused"])
                if hasattr(script, "prepare"):
                    script.prepare(args)
                elif getattr(args, "preset", None):
                    preset_config(args)
            except (SystemExit, Exception) as e:  # argparse exits; a Config raises ValueError
                said = errors.getvalue().strip().splitlines()[-1:] or [f"{type(e).__name__}: {e}"]
                problems.append(f"{name} ({kind}): {said[0]}")
    return problems


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--check", action="store_true", help="parse every section's command line; run nothing"
    )
    parser.add_argument("--out", default=None, help="where the JSON, log and archive go")
    parser.add_argument("--budget-seconds", type=float, default=540)
    parser.add_argument("--only", nargs="+", default=None, help="run only these sections")
    parser.add_argument("--toy", action="store_true", help="tiny sizes (the CPU test)")
    parser.add_argument(
        "--runs",
        default=RUNS,
        help="where resumable sections checkpoint (RUNS/<section>; the same call again "
        "resumes them) (%(default)s)",
    )
    args = parser.parse_args()
    if args.check:
        problems = check()
        print("\n".join(problems) or f"all {len(SECTIONS)} sections' command lines parse")
        sys.exit(1 if problems else 0)
    if args.out is None:
        parser.error("--out is required (unless --check)")
    summary = run_suite(args.out, args.budget_seconds, args.toy, args.only, args.runs)
    failed = [r["section"] for r in summary["sections"] if r["status"].startswith("failed")]
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
