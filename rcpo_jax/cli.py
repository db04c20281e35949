"""Command line: `python -m rcpo_jax train|sweep|eval|plot|render`, every Config field a flag.

Errors read `error: <field or file>: <what is wrong>; <what to do>` on stderr (`error:
argument --flag: ...` where a flag gave the value), with exit code 2 for bad input and 1
for a run that failed (divergence, an unreadable run); no traceback unless `--debug`.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import re
import sys
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

from rcpo_jax import envs, jsonio, paths, presets, rundir, suggest
from rcpo_jax.acting import make_env
from rcpo_jax.algorithms import ALGORITHMS
from rcpo_jax.config import (
    Config,
    field_allowed,
    field_help,
    field_names,
    field_type,
    per_constraint_field_names,
    refusal,
    static_field_names,
)
from rcpo_jax.evaluation import limit_verdict
from rcpo_jax.lambda_profile import last_tenth_mean


def per_constraint_value(text: str) -> float | tuple[float, ...]:
    """`0.25` -> 0.25; `0.25,0.025` or `0.25:0.025` (the form a sweep value takes, whose
    commas separate members) -> (0.25, 0.025): one value per constraint."""
    parts = [float(p) for p in text.replace(":", ",").split(",")]
    return parts[0] if len(parts) == 1 else tuple(parts)


def whole_number(text: str) -> int:
    """`1000000`, `1_000_000` or `1e6` -> 1000000: an integer, also in scientific notation."""
    try:
        return int(text)
    except ValueError:
        value = float(text)  # ValueError: _naming says what the field takes
        if not value.is_integer():
            raise ValueError(text) from None
        return int(value)


def add_config_flags(
    parser: argparse.ArgumentParser, defaults: tuple[Config, str] | None = None
) -> None:
    """One flag per Config field; its help shows the value of `defaults` (a Config and what it
    is: a preset's, for `--preset NAME --help`), by default Config's own."""
    parser.add_argument(
        "--preset",
        default=None,
        choices=presets.names(),
        help="start from a named preset (default: the --env's own, "
        + ", ".join(f"{e}: {p}" for e, p in presets.ENV_DEFAULTS.items())
        + "; other envs: Config's defaults)",
    )
    parser.add_argument(
        "--algo",
        default=None,
        choices=list(ALGORITHMS),
        metavar="NAME",
        help="an algorithm by OmniSafe's name, its fields applied over the preset (flags given "
        f"beside it win): one of {', '.join(ALGORITHMS)}",
    )
    base, source = defaults or (Config(), "Config's own")
    group = parser.add_argument_group(
        f"config fields (static fields shape the program; defaults shown: {source})"
    )
    help_text = field_help()
    allowed = field_allowed()
    for field in dataclasses.fields(Config):
        flag = "--" + field.name.replace("_", "-")
        kind = "static" if field.name in static_field_names() else "traced"
        text = f"[{kind}] {help_text[field.name]} (default: {getattr(base, field.name)})"
        if field.name == "env":
            text += f"; registered: {', '.join(envs.names())}"
        ftype = field_type(field.name)
        if ftype is bool:
            group.add_argument(
                flag,
                dest=field.name,
                default=None,
                action=argparse.BooleanOptionalAction,
                help=text,
            )
        elif ftype is tuple:
            parse = _naming(int, "integers", allowed[field.name])
            group.add_argument(
                flag, dest=field.name, default=None, type=parse, nargs="+", metavar="N", help=text
            )
        elif field.name in per_constraint_field_names():
            word = "a number, or one per constraint (a,b or a:b)"
            parse = _naming(per_constraint_value, word, allowed[field.name])
            group.add_argument(flag, dest=field.name, default=None, type=parse, help=text)
        else:
            parse = {int: whole_number, float: float}.get(ftype)
            if parse is not None:
                word = "an integer (1e6 and 1_000_000 too)" if ftype is int else "a number"
                parse = _naming(parse, word, allowed[field.name])
            group.add_argument(flag, dest=field.name, default=None, type=parse or ftype, help=text)


def _naming(parse: Callable[[str], Any], word: str, allowed: Any) -> Callable:
    """`parse`, whose failure says the form the field takes and its allowed values (as
    Config's own errors do; argparse names the flag) instead of "invalid float value"."""

    def parsed(text: str) -> Any:
        try:
            return parse(text)
        except ValueError:
            also = f"; allowed: {allowed}" if allowed else ""
            raise argparse.ArgumentTypeError(f"must be {word}{also} (got {text!r})") from None

    return parsed


def config_from_args(
    args: argparse.Namespace, saved: dict[str, Any] | None = None, notes: list | None = None
) -> Config:
    """The Config the flags describe: preset (or defaults), then `--algo`'s fields, then the
    fields given as flags.

    Without `--preset`, `--env` starts from that env's preset in `presets.ENV_DEFAULTS`
    (HalfCheetah's large-batch settings, not CartPole's defaults), and says so on stderr.
    `saved` (from `saved_run`) is the base instead when no `--preset` is given. What else it
    notes (the fields `--algo` set, a lambda fixed at 0 by Config's defaults) goes to stderr
    once the config is valid, or into `notes` when given (`train` prints them once its options
    are checked, just before the run, so that a refused command still prints one error line).
    """
    preset = args.preset
    said, notes = notes is None, [] if notes is None else notes  # an error stays one line
    if saved is not None and preset is None:  # --resume alone continues the saved config
        base = Config.from_dict(saved["config"])
    else:
        from_env = preset is None and args.env in presets.ENV_DEFAULTS
        if from_env:
            preset = presets.ENV_DEFAULTS[args.env]
        base = Config.preset(preset) if preset else Config()
        defaults = not preset or not presets.PRESETS[preset]  # Config's own defaults
        # Whether lambda stays where it starts: neither the preset nor a flag moves it.
        fixed = not base.learns_multiplier and not _flags_move_lambda(args)
        if from_env and not defaults:
            note = f"--env {args.env}: starting from preset {preset}"
            if fixed:
                note += " (lagrange_lr 0: lambda stays fixed; pass --lagrange-lr for RCPO)"
            print(note, file=sys.stderr)
        train = getattr(args, "command", None) == "train"  # a sweep's axes may set lambda
        at_zero = fixed and not base.lagrange_init and args.lagrange_init is None
        if train and at_zero and defaults:
            notes.append(
                "note: Config's defaults kept lambda fixed at 0 (plain PPO); pass --lagrange-lr "
                "for RCPO, or --preset cartpole-seed (the seed's RCPO run)"
            )
        elif train and at_zero and args.preset:
            notes.append(
                f"note: preset {preset} keeps lambda fixed at 0 (plain PPO); pass --lagrange-lr "
                "(or --pid-kp) for RCPO"
            )
    given = _given_fields(args)
    if args.algo is not None:
        entry = ALGORITHMS[args.algo]
        changed = [f"{k}={v!r}" for k, v in entry.items()
                   if k not in given and getattr(base, k) != v]  # fmt: skip
        if changed:
            notes.append(f"note: --algo {args.algo} set {', '.join(changed)}")
        base = base.replace(**entry)
    config = base.replace(**given)
    if getattr(args, "command", None) == "train" and _deployed_c_unread(config):
        notes.append(
            "note: --constraint-policy deployed: nothing reads the deployed policy's C here "
            f"(lambda fixed: lagrange_lr, pid_kp and pid_kd 0; {config.policy_update!r} has no "
            "gap of its own), so each update's second rollout only measures it (the metrics' "
            "constraint); pass --lagrange-lr to constrain it"
        )
    for note in notes if said else ():
        print(note, file=sys.stderr)
    return config


def _flags_move_lambda(args: argparse.Namespace) -> bool:
    """Whether the flags give the multiplier a rule of their own: --algo, --lagrange-lr or a
    PID gain (whatever its value: a flag given is the user's choice, and says nothing)."""
    rule = ("lagrange_lr", "pid_kp", "pid_kd")
    return args.algo is not None or any(getattr(args, f, None) is not None for f in rule)


def _deployed_c_unread(config: Config) -> bool:
    """Whether a run's deployed-policy rollout feeds nothing: a fixed multiplier and a policy
    update without a constraint gap of its own (CPO's and PCPO's read C)."""
    return (
        config.constraint_policy == "deployed"
        and not config.learns_multiplier
        and config.policy_update not in ("cpo", "pcpo")
    )


def _given_fields(args: argparse.Namespace) -> dict[str, Any]:
    """The Config fields given as flags."""
    changes = {
        f.name: getattr(args, f.name)
        for f in dataclasses.fields(Config)
        if getattr(args, f.name) is not None
    }
    if "hidden_sizes" in changes:
        changes["hidden_sizes"] = tuple(changes["hidden_sizes"])
    return changes


def saved_run(args: argparse.Namespace) -> dict[str, Any] | None:
    """With `--resume`, the config and axes saved in `--run-dir` (None without a readable run).

    A resumed run starts from them, so `--resume` alone continues it; flags given beside it
    must agree with them, except a larger `--total-timesteps` (which extends the run),
    `--preset` starts over from the preset as a new run would (the run directory then checks
    that the two agree). `--resume` on a directory that holds no run is refused: starting a
    fresh run from the flags alone would hide a mistyped path.
    """
    if not args.resume or not args.run_dir:
        return None
    if not os.path.isdir(args.run_dir) or not os.listdir(args.run_dir):
        state = "does not exist" if not os.path.exists(args.run_dir) else "is empty"
        raise UsageError(
            f"--resume: {args.run_dir} {state}, so there is no run to resume; check the path, "
            "or drop --resume to start a new run there"
        )
    if not rundir.holds_run(args.run_dir):
        return None  # not a run directory: the run directory refuses it, touching nothing
    try:
        return rundir.read_saved(args.run_dir)
    except rundir.CheckpointError:
        return None  # the run directory reports it when the run starts, with the same message


def parse_axes(specs: list[str], config: Config, flag: str = "--sweep") -> dict[str, list[Any]]:
    """`["lagrange_init=0,0.1,1", "seed=0,1,2"]` -> {"lagrange_init": [0.0, 0.1, 1.0], ...}."""
    axes: dict[str, list[Any]] = {}
    for spec in specs:
        name, sep, values = spec.partition("=")
        name = name.strip().replace("-", "_")
        if not sep or not values:
            raise ValueError(f"{flag}: expected NAME=V1,V2,... (got {spec!r})")
        if not hasattr(config, name):
            near = suggest.hint(name, field_names())
            raise ValueError(f"{name}: not a Config field (in {flag} {spec!r}){near}")
        if name in axes:
            raise ValueError(f"{name}: given twice (in {flag} {spec!r})")
        kind = field_type(name)
        # a vector value is a:b (one per constraint)
        cast = per_constraint_value if name in per_constraint_field_names() else kind
        parsed = []
        for value in values.split(","):
            try:
                parsed.append(cast(value))
            except ValueError:
                why = refusal(name, value)  # what the field takes
                takes = f": {why.removeprefix(name + ': ')}" if why else ""
                msg = f"{name}: {flag} values must be {kind.__name__}s (got {values!r}){takes}"
                raise ValueError(msg) from None
        axes[name] = parsed
    return axes


def combine_axes(
    config: Config, zipped: dict[str, list], product: dict[str, list]
) -> dict[str, list]:
    """The zipped axes as one axis, crossed with every `--grid` axis (the last fastest)."""
    from rcpo_jax.runner import check_axes, grid

    if zipped:
        check_axes(config, zipped)  # zipped axes of one length, before they are crossed
    if not product:
        return zipped
    if not zipped:
        return grid(**product)
    clash = sorted(set(zipped) & set(product))
    if clash:
        raise ValueError(f"{clash[0]}: is both a --sweep and a --grid axis; give it once")
    size = len(next(iter(zipped.values())))
    rows = grid(row=list(range(size)), **product)
    out = {k: [v[i] for i in rows["row"]] for k, v in zipped.items()}
    return {**out, **{k: v for k, v in rows.items() if k != "row"}}


def _fmt(value: Any, spec: str) -> str:
    """A number, or one per constraint joined by '/'; '-' where not finite."""
    values = np.ravel(np.asarray(value, np.float64))
    return "/".join("-" if not np.isfinite(v) else format(v, spec).strip() for v in values)


def summary(result) -> str:
    """Final return, cost and multiplier per member, the constraint estimate C over the last
    10% of updates against the limit ("met" / "over"), and the speed of what was trained."""
    m = result.metrics
    if not result.is_sweep:
        m = {k: v[None] for k, v in m.items()}
    labels = [
        ", ".join(f"{k}={v[i]}" for k, v in result.axes.items()) if result.is_sweep else "run"
        for i in range(result.num_members)
    ]
    config = result.config
    tail_c = last_tenth_mean(m["constraint"])  # what the multiplier compares with the limit
    header = ["member (final values)", "return", "cost/step", "lambda", "C last 10%", "limit"]
    rows = []
    for i, label in enumerate(labels):
        limit = config.member(result.axes, i).effective_cost_limit
        rows.append([
            label,
            _fmt(m["episode_return"][i, -1], ".2f"),
            _fmt(m["episode_cost"][i, -1], ".4f"),
            _fmt(m["lagrange_multiplier"][i, -1], ".4g"),
            _fmt(tail_c[i], ".4g"),
            limit_verdict(tail_c[i], limit),
        ])  # fmt: skip
    # each column as wide as its widest cell (several constraints print 'a/b'): aligned
    widths = [max(len(r[j]) for r in [header, *rows]) for j in range(len(header))]
    widths = [max(40, widths[0] + 1), *(max(10, w) for w in widths[1:])]
    lines = [
        " ".join(f"{cell:<{w}}" if j == 0 else f"{cell:>{w}}" for j, (cell, w) in
                 enumerate(zip(r, widths, strict=True)))
        for r in [header, *rows]
    ]  # fmt: skip
    if not np.isfinite(m["episode_return"][:, -1]).all():
        env = make_env(config)
        lines.append(
            f"(-: no training episode has finished yet: {config.env}'s episodes last up to "
            f"{env.max_episode_steps} steps and each env ran "
            f"{config.num_updates * config.num_steps}; train longer, or evaluate the policy)"
        )
    trained = result.trained_updates if result.trained_updates is not None else config.num_updates
    if trained == 0:
        lines.append("nothing left to train: the run in the run directory is complete")
    else:
        steps = result.num_members * trained * config.batch_size
        lines.append(
            f"compile {result.compile_seconds:.1f} s, run {result.run_seconds:.1f} s "
            f"({steps / max(result.run_seconds, 1e-9):,.0f} steps/s over {steps:,} steps trained)"
        )
    return "\n".join(lines)


def _write_json(result, path: str) -> None:
    data = {
        "config": result.config.to_dict(),
        "axes": result.axes,
        "compile_seconds": result.compile_seconds,
        "run_seconds": result.run_seconds,
        "metrics": {k: np.asarray(v).tolist() for k, v in result.metrics.items()},
    }
    with open(paths.prepare_new_path("--json", path), "x") as f:  # never overwrites
        jsonio.dump(data, f)


def check_new_path(flag: str, path: str | None) -> None:
    """A path the command will write, checked before any work: it must not exist; missing
    parent folders are created (the library's one rule: `rcpo_jax.paths`)."""
    if path:
        paths.check_new_path(flag, path)


def _axis_spec(name: str, values: list) -> str:
    """A saved sweep axis as the `--sweep NAME=V1,V2` text that gives it back."""

    def one(v):
        return ":".join(repr(x) for x in v) if isinstance(v, list) else repr(v)

    return f"{name}={','.join(one(v) for v in values)}"


def _add_run_flags(p: argparse.ArgumentParser, sweep: bool, defaults=None) -> None:
    add_config_flags(p, defaults)
    g = p.add_argument_group("running")
    shown = g.add_mutually_exclusive_group()  # argparse refuses both: "not allowed with"
    shown.add_argument("--quiet", action="store_true", help="no progress output")
    shown.add_argument(
        "--bar", action="store_true", help="a tqdm progress bar instead of the table"
    )
    g.add_argument(
        "--chunk-updates",
        type=int,
        default=None,
        help="updates per chunk, one progress row each (default: about a tenth of the run); "
        "the compiled chunk is the next power of two long (at least 8), so chunks up to it "
        "share it",
    )
    g.add_argument("--run-dir", default=None, help="directory for logs, checkpoints and policy")
    g.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in --run-dir with its saved config (and sweep axes); flags given "
        "beside it must agree with those, except a larger --total-timesteps, which extends a "
        "finished run (not with anneal_lr)",
    )
    g.add_argument(
        "--checkpoint-every",
        type=int,
        default=1,
        help="chunks between checkpoints (%(default)s; 0: only at the end)",
    )
    g.add_argument("--tensorboard", action="store_true", help="also write TensorBoard events")
    g.add_argument(
        "--on-divergence",
        choices=("raise", "freeze"),
        default="raise",
        help="stop on a non-finite member, or freeze it and go on",
    )
    g.add_argument("--eval-every", type=int, default=0, help="evaluate every N chunks (0: no)")
    g.add_argument("--eval-episodes", type=int, default=10, help="episodes per evaluation")
    g.add_argument("--save", default=None, help="save the trained policy to this new directory")
    g.add_argument("--json", default=None, help="write metrics to this new JSON file")
    if sweep:
        g.add_argument(
            "--sweep",
            action="append",
            default=[],
            metavar="NAME=V1,V2",
            help="a zipped sweep axis over a traced field, e.g. --sweep lagrange_init=0,0.1,1; "
            "several --sweep axes are zipped (same length, one member per position); a value "
            "with one entry per constraint is written a:b, e.g. "
            "--sweep cost_limit=0.2:0.02,0.3:0.03",
        )
        g.add_argument(
            "--grid",
            action="append",
            default=[],
            metavar="NAME=V1,V2",
            help="a grid axis: members are the product of all --grid axes (and of the zipped "
            "--sweep axes taken as one), e.g. --grid lagrange_init=0,1,10 --grid seed=0,1,2 "
            "runs 9 members",
        )


def _add_source_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--policy", default=None, help="a directory written by --save / Result.save")
    p.add_argument("--run-dir", default=None, help="a run directory (uses its saved policy)")
    p.add_argument("--member", type=int, default=None, help="sweep member to use")


class _Parser(argparse.ArgumentParser):
    """argparse with the one error style of this CLI, and no abbreviated flags: a misspelled
    `--total-timestep` is refused with the nearest flag, not taken for `--total-timesteps`."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        switch = re.match(r"argument (--[\w-]+)/(--no-[\w-]+): ignored explicit argument", message)
        choice = re.match(r"(.*invalid choice: '(.*)') (\(choose from (.*)\))$", message)
        if switch:  # `--anneal-lr=false`: a switch takes no value
            message = f"{message}: {_switch_advice(*switch.groups())}"
        elif choice:  # `--algo ppolag`: the choice spelled nearly so
            head, value, tail, known = choice.groups()
            near = suggest.hint(value, re.findall(r"'([^']*)'", known))
            message = f"{head}{near} {tail}"
        raise UsageError(f"{message} (see {self.prog} --help)")


class UsageError(ValueError):
    """Bad input on the command line."""


# What users type for flags of other names: `--lr` and `--learning-rate` mean the learning
# rates. An alias names flags (without their dashes) or the word the flags share.
_RATES = ["actor-lr", "critic-lr", "lagrange-lr", "cost-critic-lr"]
FLAG_ALIASES: dict[str, list[str] | str] = {
    "lr": _RATES,
    "learning-rate": _RATES,
    "rate": _RATES,
    "lambda": "lagrange",
    "multiplier": "lagrange",
    "alpha": ["cost-limit"],
    "limit": ["cost-limit"],
    "threshold": ["cost-limit"],
    "envs": ["num-envs"],
    "steps": ["num-steps", "total-timesteps"],
    "timesteps": ["total-timesteps"],
    "epochs": ["update-epochs"],
    "minibatches": ["num-minibatches"],
    "entropy": ["ent-coef"],
    "out": ["json", "save"],
}


def nearest_flags(flag: str, known: list[str]) -> list[str]:
    """The known flags an unknown `flag` most likely meant: a near spelling of one, the flags
    an alias (FLAG_ALIASES, spelled nearly right) names, the flags holding its words, or
    the nearest spellings."""
    import difflib

    names = [k.removeprefix("--") for k in known]
    text = flag.split("=")[0].lstrip("-").lower().replace("_", "-")
    words = text.split("-")
    if len(words) > 1:  # `--lambda-lr`: a word alias inside a longer flag
        swap = {k: v for k, v in FLAG_ALIASES.items() if isinstance(v, str)}
        text = "-".join(swap.get(w, w) for w in words)
    close = difflib.get_close_matches(text, names, n=1, cutoff=0.85)
    alias = difflib.get_close_matches(text, FLAG_ALIASES, n=1, cutoff=0.8)
    if close and text not in FLAG_ALIASES:
        found = close
    elif alias:
        target = FLAG_ALIASES[alias[0]]
        found = (
            [n for n in target if n in names]
            if isinstance(target, list)
            else [n for n in names if target in n.split("-")]
        )
    else:
        words = set(text.split("-"))
        found = [n for n in names if words <= set(n.split("-"))]
        found = found or difflib.get_close_matches(text, names, n=3, cutoff=0.6)
    return ["--" + n for n in found]


_TRUTH_WORDS = ("true", "false", "yes", "no", "on", "off", "1", "0")


def _switch_advice(on: str, off: str) -> str:
    return f"{on} is a switch and takes no value: write {on} for true, {off} for false"


def _unrecognized(
    parser: argparse.ArgumentParser, command: str, unknown: list[str], argv: list[str] = ()
) -> str:
    """What `unknown` arguments of `command` are, with the nearest known flags (and, for a
    value given to a switch, `--anneal-lr false`, how to write it)."""
    sub = parser.commands[command]
    known = sorted(_long_flags(sub))
    text = f"unrecognized arguments: {' '.join(unknown)}"
    switches = {
        o: a.option_strings
        for a in sub._actions
        if isinstance(a, argparse.BooleanOptionalAction)
        for o in a.option_strings
    }
    for flag, value in zip(argv, argv[1:], strict=False):
        if flag in switches and value.lower() in _TRUTH_WORDS and value in unknown:
            return f"{text}; {_switch_advice(*switches[flag])} (see {sub.prog} --help)"
    flags = [flag.split("=", 1)[0] for flag in unknown if flag.startswith("--")]
    elsewhere = {
        flag: [name for name, other in parser.commands.items() if flag in _long_flags(other)]
        for flag in flags
        if flag not in known
    }
    for flag in flags:
        if flag in _PYTHON_KEYWORDS and _PYTHON_KEYWORDS[flag][0] in known:
            return f"{text}; {_PYTHON_KEYWORDS[flag][1]} (see {sub.prog} --help)"
        if elsewhere.get(flag):
            names = " / ".join(f"`{parser.prog} {c}`" for c in elsewhere[flag])
            text += f"; {flag} is an option of {names}, not of `{command}`"
            return f"{text} (see {sub.prog} --help)"
    near = [m for flag in flags for m in nearest_flags(flag, known)]
    if near:
        text += f"; did you mean {' / '.join(dict.fromkeys(near))}?"
    return f"{text} (see {sub.prog} --help)"


# Python's keyword arguments that the command line spells otherwise: flag -> (a flag that
# must exist for the advice to hold, the advice).
_PYTHON_KEYWORDS = {
    "--progress": (
        "--bar",
        "the command line prints a progress line per chunk by default; --bar draws a bar, "
        "--quiet prints none (Python's train(progress=...))",
    ),
}


def _long_flags(sub: argparse.ArgumentParser) -> set[str]:
    return {o for a in sub._actions for o in a.option_strings if o.startswith("--")}


def help_defaults(argv: list[str]) -> tuple[Config, str] | None:
    """For `--help` beside `--preset NAME` (or `--env NAME`, which starts from that env's
    preset): that preset's Config, so the help shows the values the run would start from."""
    if "-h" not in argv and "--help" not in argv:
        return None
    given = {}
    for i, arg in enumerate(argv):
        for flag in ("--preset", "--env"):
            if arg == flag and i + 1 < len(argv):
                given[flag] = argv[i + 1]
            elif arg.startswith(flag + "="):
                given[flag] = arg.split("=", 1)[1]
    preset = given.get("--preset") or presets.ENV_DEFAULTS.get(given.get("--env", ""))
    if preset not in presets.PRESETS:
        return None  # argparse names a mistyped preset; Config's own values shown meanwhile
    return Config.preset(preset), f"preset {preset}"


def build_parser(defaults: tuple[Config, str] | None = None) -> argparse.ArgumentParser:
    """The command line; `defaults` (see `help_defaults`) is what its help shows as defaults."""
    parser = _Parser(
        prog="python -m rcpo_jax",
        description="RCPO-PPO in JAX: train, sweep, eval, plot, render.",
    )
    parser.epilog = (
        "Add --debug anywhere to see the traceback of an error. --import MODULE_OR_FILE.py "
        "(anywhere, repeatable) imports your code first, so that the envs it registers "
        "(rcpo_jax.envs.register, e.g. a from_brax / from_playground / from_gymnax env) can "
        "be named with --env and a policy saved with one can be evaluated."
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    parser.commands = sub.choices  # name -> its parser (for the unrecognized-flag hint)
    _add_run_flags(sub.add_parser("train", help="train one agent"), False, defaults)
    _add_run_flags(sub.add_parser("sweep", help="train a vmapped sweep"), True, defaults)
    about = (
        "the lambda profile: every fixed lambda and the config's learned multiplier, --seeds "
        "seeds each, one sweep, evaluated; plots return against cost with the limit marked"
    )
    p = sub.add_parser("profile", help=about, description=about)
    add_config_flags(p, defaults)
    p.add_argument(
        "--lambdas", default="0,0.01,0.1,1,10", help="fixed lambdas, comma-separated (%(default)s)"
    )
    p.add_argument("--seeds", type=int, default=3, help="seeds per lambda (%(default)s)")
    p.add_argument("--no-learned", action="store_true", help="only the fixed lambdas")
    p.add_argument(
        "--eval-episodes", type=int, default=10, help="episodes per member (%(default)s)"
    )
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.add_argument("--out", required=True, help="PNG path (must not exist)")
    p.add_argument("--json", default=None, help="also write the numbers to this new JSON file")
    p = sub.add_parser("eval", help="evaluate a saved policy on fresh episodes")
    _add_source_flags(p)
    p.add_argument("--episodes", type=int, default=10, help="fresh episodes (%(default)s)")
    p.add_argument("--stochastic", action="store_true", help="sample actions (default: mode)")
    p.add_argument("--seed", type=int, default=0, help="seed of the episodes' starts (%(default)s)")
    p.add_argument(
        "--simulator",
        default=None,
        help="mujoco: run the episodes on MuJoCo C via Gymnasium (the MJX envs: halfcheetah "
        "and the velocity suite); default: the env as trained, on its own simulator (mjx for "
        'the MJX envs, jax for cartpole envs); the JSON\'s "simulator" says which ran',
    )
    p = sub.add_parser("plot", help="plot return, cost and lambda of a run directory")
    p.add_argument("--run-dir", required=True, help="a run directory (train/sweep --run-dir)")
    p.add_argument("--out", required=True, help="PNG path (must not exist)")
    p = sub.add_parser("render", help="render a saved policy's episode to a GIF")
    _add_source_flags(p)
    p.add_argument("--out", required=True, help="GIF path (must not exist)")
    p.add_argument("--steps", type=int, default=300, help="episode steps at most (%(default)s)")
    p.add_argument("--every", type=int, default=2, help="keep every N-th frame")
    p.add_argument("--seed", type=int, default=0, help="seed of the episode's start (%(default)s)")
    return parser


def _policy_from(args):
    from rcpo_jax.policy_io import load

    if bool(args.policy) == bool(args.run_dir):
        raise UsageError("--policy/--run-dir: give exactly one of --policy DIR or --run-dir DIR")
    flag, where = ("--policy", args.policy) if args.policy else ("--run-dir", args.run_dir)
    if not os.path.exists(where):
        raise FileNotFoundError(f"{flag}: {where} does not exist")
    try:
        return load(where, member=args.member)  # a run directory's policy folder too
    except FileNotFoundError as error:  # load's message, naming the flag given
        raise FileNotFoundError(str(error).replace("path: ", f"{flag}: ", 1)) from None


def _train(args) -> int:
    from rcpo_jax import runner

    saved = saved_run(args)
    _check_run_kind(args, saved)
    notes: list[str] = []
    config = config_from_args(args, saved, notes)
    axes = None
    if args.command == "sweep":
        if not args.sweep and not args.grid and saved and saved.get("axes"):
            args.sweep = [_axis_spec(name, values) for name, values in saved["axes"].items()]
        if not args.sweep and not args.grid:
            raise UsageError("--sweep/--grid: give at least one axis, e.g. --sweep seed=0,1,2")
        zipped = parse_axes(args.sweep, config)
        axes = combine_axes(config, zipped, parse_axes(args.grid, config, "--grid"))
        runner.check_axes(config, axes)
    _check_outputs_apart(args)
    check_new_path("--json", args.json)
    check_new_path("--save", args.save)
    options = dict(
        chunk_updates=args.chunk_updates,
        progress=False if args.quiet else ("bar" if args.bar else "table"),
        run_dir=args.run_dir,
        resume=args.resume,
        checkpoint_every=args.checkpoint_every,
        tensorboard=args.tensorboard,
        on_divergence=args.on_divergence,
        eval_every=args.eval_every,
        eval_episodes=args.eval_episodes,
    )
    runner.RunOptions(**options).validate(config.num_updates)  # a refusal stays one line
    make_env(config)  # a missing extra too
    if args.run_dir:  # and the run directory's refusals, before the notes
        listed = None if axes is None else {k: list(v) for k, v in axes.items()}  # as sweep's
        rundir.check_run_dir(args.run_dir, config, listed, resume=args.resume)
    for note in notes:  # what --algo set, before the run, where the user reads it first
        print(note, file=sys.stderr)
    if axes is None:
        result = runner.train(config, **options)
    else:
        result = runner.sweep(config, **options, **axes)
    print(summary(result))
    if not args.run_dir and not args.save:
        print(
            "note: the trained policy was not kept; pass --save DIR or --run-dir DIR to keep it",
            file=sys.stderr,
        )
    if args.save:  # the policy first: it is what a failed write after it would lose
        print(f"saved policy to {result.save(args.save)}")
    if args.json:
        _write_json(result, args.json)
        print(f"wrote metrics to {args.json}")
    if args.run_dir:
        member = " --member N" if axes is not None else ""
        print(
            f"run directory {args.run_dir}: its policy/ loads with rcpo_jax.load or eval "
            f"--run-dir {args.run_dir}{member}"
        )
    return 0


def _check_outputs_apart(args) -> None:
    """UsageError before training when two of the run's outputs would be one path: --json and
    --save the same, or --save / --json inside the --run-dir the run writes."""
    where = os.path.realpath  # absolute, links resolved
    if args.json and args.save and where(args.json) == where(args.save):
        raise UsageError(f"--json, --save: both name {args.save}; give each its own path")
    if args.run_dir:
        run_dir = where(args.run_dir)
        for flag, path in (("--save", args.save), ("--json", args.json)):
            if path and os.path.commonpath([run_dir, where(path)]) == run_dir:
                raise UsageError(
                    f"{flag}: {path} lies inside --run-dir {args.run_dir}, which the run "
                    "writes (its policy/ is kept there); choose a path outside it"
                )


def _check_run_kind(args, saved: dict[str, Any] | None) -> None:
    """`train --resume` on a sweep's run directory (or `sweep --resume` on a single run's)."""
    if saved is None:
        return
    axes = saved.get("axes")
    if args.command == "train" and axes:
        members = len(next(iter(axes.values())))
        raise UsageError(
            f"--run-dir: {args.run_dir} holds a sweep of {members} members; continue it with "
            f"`python -m rcpo_jax sweep --run-dir {args.run_dir} --resume`"
        )
    if args.command == "sweep" and not axes and not args.sweep and not args.grid:
        raise UsageError(
            f"--run-dir: {args.run_dir} holds a single run, not a sweep; continue it with "
            f"`python -m rcpo_jax train --run-dir {args.run_dir} --resume`"
        )


def _profile(args) -> int:
    from rcpo_jax.lambda_profile import MEASURES, profile, write_json

    config = config_from_args(args)
    try:
        lambdas = [float(x) for x in args.lambdas.split(",")]
    except ValueError:
        raise UsageError(
            f"--lambdas: expected numbers like 0,0.1,1 (got {args.lambdas!r})"
        ) from None
    check_new_path("--out", args.out)
    check_new_path("--json", args.json)
    prof = profile(
        config,
        lambdas,
        seeds=args.seeds,
        learned=not args.no_learned,
        eval_episodes=args.eval_episodes,
        progress=False if args.quiet else "table",
    )
    limit = f"<= {prof.cost_limit:g}"
    print(f"{'member':<34} {'n':>3} {'return':>10} {'train cost':>11} {'eval cost':>10}  {limit}?")
    for row in prof.means():
        name = f"{row['kind']} lambda={row['lambda']:.4g}"
        cost = {
            m: "nan" if row[f"{m}_cost"] is None else f"{row[f'{m}_cost']:.4f}" for m in MEASURES
        }
        ok = "/".join("yes" if row[f"meets_limit_{m}"] else "no" for m in MEASURES)
        print(
            f"{name:<34} {row['members']:>3} {row['return']:>10.2f} {cost['train']:>11} "
            f"{cost['eval']:>10}  {ok} (train/eval)"
        )
    print(f"wrote {prof.plot(args.out)}")
    if args.json:
        print(f"wrote {write_json(prof, args.json)}")
    return 0


def _dispatch(args) -> int:
    if args.command in ("train", "sweep"):
        return _train(args)
    if args.command == "profile":
        return _profile(args)
    if args.command == "eval":
        from rcpo_jax.evaluation import evaluate

        if args.episodes <= 0:
            raise ValueError(f"--episodes: must be a positive integer (got {args.episodes})")
        policy = _policy_from(args)
        deterministic = not args.stochastic
        stats = evaluate(policy, None, args.episodes, deterministic, args.seed, args.simulator)
        print(jsonio.dumps({"env": policy.config.env, "member": policy.member, **stats}, indent=1))
        return 0
    if args.command == "plot":
        from rcpo_jax.result import load_run

        check_new_path("--out", args.out)
        print(f"wrote {load_run(args.run_dir, params=False).plot(args.out)}")
        return 0
    from rcpo_jax.rendering import check_gif_path, render

    check_gif_path("--out", args.out)
    policy = _policy_from(args)
    totals = render(policy, args.out, steps=args.steps, every=args.every, seed=args.seed)
    print(jsonio.dumps(totals))
    return 0


def _show_warning(message, category, filename, lineno, file=None, line=None):
    print(f"warning: {message}", file=sys.stderr)


def _import_user_code(argv: list[str]) -> list[str]:
    """Import every `--import X` (a module name or a .py file); return argv without them."""
    import importlib
    import importlib.util

    rest, targets = [], []
    i = 0
    while i < len(argv):
        if argv[i] == "--import":
            if i + 1 >= len(argv):
                raise UsageError("--import: needs a module name or a .py file")
            targets.append(argv[i + 1])
            i += 2
            continue
        if argv[i].startswith("--import="):
            targets.append(argv[i].split("=", 1)[1])
        else:
            rest.append(argv[i])
        i += 1
    for target in targets:
        if target.endswith(".py"):
            if not os.path.isfile(target):
                raise UsageError(f"--import: {target} is not a file")
            name = os.path.splitext(os.path.basename(target))[0]
            spec = importlib.util.spec_from_file_location(name, target)
            module = importlib.util.module_from_spec(spec)
            sys.modules[name] = module
            spec.loader.exec_module(module)
        else:
            try:
                importlib.import_module(target)
            except ModuleNotFoundError as err:
                raise UsageError(f"--import: no module {target!r} ({err})") from None
    return rest


def main(argv: list[str] | None = None) -> int:
    """Run the command line; on an error print one line and exit (2: bad input, 1: failed run)."""
    from rcpo_jax.rundir import CheckpointError
    from rcpo_jax.runner import DivergenceError

    argv = sys.argv[1:] if argv is None else list(argv)
    debug = "--debug" in argv
    argv = [a for a in argv if a != "--debug"]
    args = None
    try:
        if argv[:1] == ["render"]:  # before any MJX env imports MuJoCo
            from rcpo_jax.rendering import default_headless_gl

            default_headless_gl()
        argv = _import_user_code(argv)
        parser = build_parser(help_defaults(argv))
        args, unknown = parser.parse_known_args(argv)
        if unknown:
            raise UsageError(_unrecognized(parser, args.command, unknown, argv))
        with warnings.catch_warnings():
            if not debug:
                warnings.showwarning = _show_warning
            return _dispatch(args)
    except (DivergenceError, CheckpointError, RuntimeError) as err:
        if debug:
            raise
        print(f"error: {err}", file=sys.stderr)
        raise SystemExit(1) from None
    except (ValueError, OSError, ModuleNotFoundError) as err:
        if debug:
            raise
        print(f"error: {_naming_the_flag(err, argv, args)}", file=sys.stderr)
        raise SystemExit(2) from None
    except KeyboardInterrupt:
        if debug:
            raise
        print(_interrupted(args), file=sys.stderr)
        raise SystemExit(130) from None


def _naming_the_flag(err: Exception, argv: list[str], args) -> str:
    """A refusal that names a field or option the user gave as a flag (`total_timesteps: must
    be ...`, `eval_every: ...`) names the flag as typed, as argparse's own refusals do:
    `argument --total-timesteps: must be ... (see python -m rcpo_jax train --help)`. A name
    that came from elsewhere (a --sweep or --grid axis, a saved run) is left as it is."""
    text = str(err)
    name, sep, rest = text.partition(": ")
    if isinstance(err, UsageError) or not sep or not re.fullmatch(r"[a-z][a-z0-9_]*", name):
        return text
    flag = "--" + name.replace("_", "-")
    if not any(a == flag or a.startswith(flag + "=") for a in argv):
        return text
    axes = [*(getattr(args, "sweep", None) or ()), *(getattr(args, "grid", None) or ())]
    if any(spec.partition("=")[0].strip().replace("-", "_") == name for spec in axes):
        return text  # typed as a flag and as an axis: the axis' refusal names the field
    command = getattr(args, "command", None)
    prog = f"python -m rcpo_jax {command}" if command else "python -m rcpo_jax"
    return f"argument {flag}: {rest} (see {prog} --help)"


def _interrupted(args) -> str:
    """One line for Ctrl-C: what the run directory keeps, and how to go on."""
    run_dir = getattr(args, "run_dir", None)
    if run_dir is None:
        return "interrupted: nothing was saved (with --run-dir a run keeps checkpoints)"
    from rcpo_jax.rundir import checkpoint_updates

    found = checkpoint_updates(run_dir)
    if not found:
        return f"interrupted: {run_dir} has no checkpoint yet (the first comes after a chunk)"
    update = found[-1]
    return (
        f"interrupted: {run_dir} keeps its checkpoint at update {update}; "
        "the same command with --resume continues from there, and eval --run-dir "
        f"{run_dir} evaluates its policy as it stands"
    )


if __name__ == "__main__":
    sys.exit(main())
