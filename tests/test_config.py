"""Every invalid config raises ValueError naming the field, before anything compiles."""

import math
import re
import warnings

import pytest

import rcpo_jax
from rcpo_jax import Config


@pytest.mark.parametrize(
    "field, value",
    [
        ("env", "pong"),
        ("total_timesteps", 0),
        ("total_timesteps", 100),
        ("num_envs", -1),
        ("num_envs", 2.5),
        ("num_steps", 0),
        ("update_epochs", 0),
        ("num_minibatches", 3),
        ("hidden_sizes", ()),
        ("hidden_sizes", (64, 0)),
        ("activation", "sigmoidish"),
        ("weight_init", "xavier"),
        ("anneal_lr", "yes"),
        ("normalize_observations", 1),
        ("constraint_estimate", "max"),
        ("seed", -1),
        ("seed", 1.5),
        ("actor_lr", -1e-3),
        ("actor_lr", 0.0),
        ("actor_lr", math.nan),
        ("critic_lr", math.inf),
        ("lagrange_lr", -0.1),
        ("lagrange_init", -1.0),
        ("cost_limit", math.nan),
        ("gamma", 0.0),
        ("gamma", 1.01),
        ("gae_lambda", -0.1),
        ("clip_eps", 0.0),
        ("ent_coef", -0.01),
        ("vf_coef", -1.0),
        ("max_grad_norm", 0.0),
        ("log_std_init", math.inf),
    ],
)
def test_invalid_field(field, value):
    with pytest.raises(ValueError, match=f"^{field}: "):
        Config().replace(**{field: value})


def test_unknown_field():
    with pytest.raises(ValueError, match="learning_rate: not a Config field"):
        Config().replace(learning_rate=1e-3)
    # The constructor itself names it too (a ValueError, and a TypeError as Python's own).
    with pytest.raises(
        ValueError,
        match=r"lagrange_lrr: not a Config field; did you mean lagrange_lr\b.*\(every field: ",
    ):
        Config(lagrange_lrr=0.1)
    # Without a near name, the whole list.
    with pytest.raises(ValueError, match=r"zzz: not a Config field \(fields are \['env', "):
        Config(zzz=0.1)
    with pytest.raises(TypeError, match="lagrange_lrr"):
        Config(lagrange_lrr=0.1)


def test_sweep_axis_errors_before_compiling():
    config = Config(total_timesteps=2048)
    with pytest.raises(ValueError, match="num_envs: is a static field"):
        rcpo_jax.sweep(config, num_envs=[4, 8])
    # Not compiled in, but one per run: every member's metrics are num_updates long.
    with pytest.raises(ValueError, match=r"total_timesteps: is a static field \(one value per"):
        rcpo_jax.sweep(config, total_timesteps=[2048, 4096])
    with pytest.raises(ValueError, match="sweep axes: must all have the same length"):
        rcpo_jax.sweep(config, seed=[0, 1], actor_lr=[1e-3])
    with pytest.raises(ValueError, match="gamma: must be in"):
        rcpo_jax.sweep(config, gamma=[0.9, 1.5])
    with pytest.raises(ValueError, match="seed: a sweep axis must be a non-empty list"):
        rcpo_jax.sweep(config, seed=3)
    with pytest.raises(ValueError, match="colour: not a Config field"):
        rcpo_jax.sweep(config, colour=[1])
    with pytest.raises(ValueError, match=r"progres: not a Config field nor an option \(.*progress"):
        rcpo_jax.sweep(config, seed=[0], progres=True)


def test_round_trip_and_preset():
    config = Config.preset("cartpole-seed")
    assert config.lagrange_lr == 0.05 and config.cost_limit == -2.0
    assert Config.from_dict(config.to_dict()) == config
    with pytest.raises(ValueError, match="preset: must be one of"):
        Config.preset("mars")


def test_fields_left_at_another_envs_defaults_are_named():
    from rcpo_jax.config import foreign_defaults, foreign_defaults_note

    # The user's case: HalfCheetah with only its length given trains on CartPole's sizes.
    note = foreign_defaults_note(Config(env="halfcheetah", total_timesteps=10**6))
    assert note.startswith("env: halfcheetah runs with fields left at Config's defaults")
    for text in ("num_envs=8 (preset: 256)", "hidden_sizes=(64, 64) (preset: (256, 256))",
                 "Config.preset('halfcheetah-fast', ...)"):  # fmt: skip
        assert text in note, text
    assert "total_timesteps" not in note  # given by name: the user's choice
    # A field given by name never counts, even at CartPole's value.
    named = [f for f, *_ in foreign_defaults(Config(env="halfcheetah", num_envs=8))]
    assert "num_envs" not in named and "num_steps" in named
    # Another env's preset: HalfCheetah's scalar torque limit would bind the velocity too.
    found = foreign_defaults(Config.preset("halfcheetah-fast", env="halfcheetah_torque_velocity"))
    assert found == [("cost_limit", "halfcheetah-fast", 0.25, (0.25, 0.025))]
    found = foreign_defaults(Config.preset("cartpole-seed", env="cartpole_position_angle"))
    assert found == [("cost_limit", "cartpole-seed", -2.0, None)]
    # The note names the preset a field came from, apart from Config's own defaults.
    note = foreign_defaults_note(Config.preset("cartpole-seed", env="halfcheetah"))
    assert "Config's defaults (CartPole's) and preset 'cartpole-seed' (cartpole's)" in note
    assert "lagrange_lr=0.05 (preset: 0.0)" in note
    # A sibling env's preset: only the limit is that env's; sizes and rates are the family's.
    found = foreign_defaults(Config.preset("halfcheetah-seed", env="halfcheetah_velocity"))
    assert found == [("cost_limit", "halfcheetah-seed", 0.25, 0.025)]
    # Nothing to say about an env on its own preset, a saved config, or CartPole.
    for quiet in (
        Config(),
        Config(env="cartpole_position_angle"),
        Config.preset("cartpole-seed"),
        Config.preset("halfcheetah-seed"),
        Config.preset("halfcheetah-velocity-seed", seed=3),
        Config.preset("halfcheetah-torque-velocity-fast"),
        Config.from_dict(Config(env="halfcheetah").to_dict()),
        Config.preset("halfcheetah-fast").replace(num_envs=8).member({"seed": [1, 2]}, 1),
    ):
        assert foreign_defaults_note(quiet) is None, quiet


def test_train_warns_about_another_envs_defaults_before_compiling(monkeypatch):
    from rcpo_jax import runner
    from rcpo_jax.config import EnvDefaultsWarning

    class Compiled(Exception):
        pass

    def refuse(*args, **kwargs):
        raise Compiled

    monkeypatch.setattr(runner, "compiled", refuse)
    config = Config.preset("cartpole-seed", env="cartpole_position_angle")
    with pytest.warns(EnvDefaultsWarning, match="cost_limit=-2.0 \\(preset: None\\)"):
        with pytest.raises(Compiled):
            rcpo_jax.train(config)


def test_a_rule_field_no_member_reads_is_named_before_compiling(monkeypatch, capsys):
    """A schedule or smoothing given while its gain is 0 (a half-typed PID rule) trains a run
    that ignores it: train, sweep and the CLI say so before compiling; a value that another
    member of the sweep reads is not warned about."""
    from rcpo_jax import runner
    from rcpo_jax.cli import main
    from rcpo_jax.config import UnreadFieldWarning, unread_fields_note

    class Compiled(Exception):
        pass

    def refuse(*args, **kwargs):
        raise Compiled

    monkeypatch.setattr(runner, "compiled", refuse)
    half = Config(lagrange_lr_final=5.0, pid_delta_p_ema_alpha=0.0)
    with pytest.warns(UnreadFieldWarning) as caught, pytest.raises(Compiled):
        rcpo_jax.train(half)
    assert str(caught[0].message) == (
        "lagrange_lr_final=5.0 has no effect while lagrange_lr is 0; pid_delta_p_ema_alpha=0.0"
        " has no effect while pid_kp is 0 (set lagrange_lr and pid_kp to use them)"
    )
    with pytest.warns(UnreadFieldWarning, match=r"^pid_d_delay=3 has no effect while pid_kd"):
        with pytest.raises(Compiled):
            rcpo_jax.sweep(Config(pid_d_delay=3, pid_kp=1.0), seed=[0, 1])
    # Read by some member, or by one constraint of two: no warning.
    assert unread_fields_note([half, half.replace(lagrange_lr=0.02, pid_kp=1.0)]) is None
    two = Config(env="cartpole_position_angle", lagrange_lr_final=3.0, lagrange_lr=(0.0, 0.1))
    assert unread_fields_note([two]) is None
    assert unread_fields_note([Config.preset("halfcheetah-fast"), Config()]) is None
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnreadFieldWarning)
        with pytest.raises(Compiled):
            rcpo_jax.train(half.replace(lagrange_lr=0.02, pid_kp=1.0))
    with pytest.raises(Compiled):
        main(["train", "--total-timesteps", "2048", "--quiet", "--lagrange-lr-final", "5"])
    assert "warning: lagrange_lr_final=5.0 has no effect while lagrange_lr is 0" in (
        capsys.readouterr().err
    )


def test_every_registered_env_names_its_own_preset():
    from rcpo_jax import envs, presets

    # The built-in envs (registered by module path): other tests register envs of their own
    # in the same process.
    built_in = [name for name, entry in envs._REGISTRY.items() if isinstance(entry, str)]
    assert "cartpole" in built_in and "humanoid_velocity" in built_in
    for name in built_in:
        preset = presets.ENV_DEFAULTS.get(name)
        assert preset in presets.PRESETS, f"{name}: no preset in presets.ENV_DEFAULTS"
        config = Config.preset(preset)
        assert config.env == name or (config.env == "cartpole" and not presets.PRESETS[preset])
        if envs.env_class(name).simulator == "mjx":  # not CartPole's defaults
            sizes = ("num_envs", "num_steps", "hidden_sizes", "update_epochs")
            cartpole = Config()
            assert config.env == name
            assert any(getattr(config, f) != getattr(cartpole, f) for f in sizes), name


def test_validation_checks_each_fields_declared_allowed_values():
    """The `allowed` a field declares (what --help and the docs' table print) is what is checked:
    every listed choice is accepted, anything else refused; an interval's ends are accepted or
    refused as it says."""
    from rcpo_jax.config import Interval, OneOf, field_allowed

    declared = field_allowed()
    assert all(declared[name] is not None for name in declared), "a field without `allowed`"
    for name, allowed in declared.items():
        if isinstance(allowed, OneOf):
            # A base that the cross-field checks accept for every choice: FOCOPS, CUP and P3O
            # read a cost critic; Saute and early termination spend a positive budget; Warp
            # is an implementation of MJX, so of an MJX env.
            env = {"env": "halfcheetah"} if name == "mjx_impl" else {}
            base = Config(advantage="cost_critic", cost_limit=1.0, **env)
            for value in allowed.values:
                assert getattr(base.replace(**{name: value}), name) == value
            for value in ("no-such-choice", 1 if True in allowed.values else None):
                with pytest.raises(ValueError, match=f"^{name}: must be {re.escape(str(allowed))}"):
                    Config().replace(**{name: value})
        elif isinstance(allowed, Interval):
            ends = ((allowed.low, allowed.open_low, -1), (allowed.high, allowed.open_high, 1))
            for end, open_, step in ends:
                if not math.isfinite(end):
                    continue
                outside = end if open_ else end + step * (1 if allowed.integer else 1e-3)
                with pytest.raises(ValueError, match=f"^{name}: must be "):
                    Config().replace(**{name: outside})
    assert Config(gamma=1.0).gamma == 1.0 and Config(gae_lambda=0.0).gae_lambda == 0.0
    assert Config(seed=2**32 - 1).seed == 2**32 - 1 and Config(lagrange_max=math.inf)
    assert str(declared["gamma"]) == "in (0, 1]" and str(declared["lagrange_lr"]) == ">= 0"


def test_configs_group_by_the_program_they_compile_to():
    from rcpo_jax.config import group_by_program

    base = Config(num_envs=4, num_steps=8)
    configs = [
        base.replace(seed=0),
        base.replace(advantage="cost_critic"),
        base.replace(seed=1, lagrange_lr=0.5),
        base.replace(advantage="cost_critic", seed=3),
        base.replace(hidden_sizes=(8,)),
    ]
    groups = group_by_program(configs)
    assert [indices for _, _, indices in groups] == [[0, 2], [1, 3], [4]]
    # Only the traced fields that differ within a group are axes; the first config is the base.
    (first, axes, _), (_, cost_axes, _), (_, alone, _) = groups
    assert first == configs[0] and axes == {"seed": [0, 1], "lagrange_lr": [0.0, 0.5]}
    assert cost_axes == {"seed": [0, 3]} and alone == {}
    assert [first.member(axes, j) for j in range(2)] == [configs[0], configs[2]]


def test_from_dict_reads_a_saved_config_as_any_json_parser_gives_it():
    """config.json is strict JSON (lagrange_max's no cap is the string "Infinity"): what
    json.load returns rebuilds the Config as written."""
    import json

    from rcpo_jax import jsonio

    config = Config(lagrange_max=float("inf"), lagrange_lr=0.02)
    parsed = json.loads(jsonio.dumps(config.to_dict()))
    assert parsed["lagrange_max"] == "Infinity"
    assert Config.from_dict(parsed) == config
