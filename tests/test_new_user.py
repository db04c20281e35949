"""What a new user hit (issue 23, item 6): each case as the user typed it, and what it must do."""

import json

import numpy as np
import pytest

import rcpo_jax
from rcpo_jax import Config
from rcpo_jax.cli import main


def test_a_loaded_policy_evaluates_like_the_result_it_came_from(tiny_result, tmp_path):
    policy = rcpo_jax.load(tiny_result.save(str(tmp_path / "policy")))
    loaded = rcpo_jax.evaluate(policy, num_episodes=3)
    direct = rcpo_jax.evaluate(tiny_result, num_episodes=3)
    assert loaded == direct and loaded["episodes"] == 3
    assert "member" not in loaded  # a single run has no member to name


def test_a_loaded_sweep_member_evaluates_with_its_label(tiny_sweep, tmp_path):
    policy = rcpo_jax.load(tiny_sweep.save(str(tmp_path / "sweep")), member=1)
    stats = rcpo_jax.evaluate(policy, num_episodes=2)
    assert stats["member"] == 1 and stats["sweep"] == {"seed": 1, "lagrange_init": 2.0}
    same = rcpo_jax.evaluate(tiny_sweep.member(1), num_episodes=2)
    assert {k: v for k, v in stats.items() if k not in ("member", "sweep")} == same


def test_sweep_evaluation_labels_each_member_with_its_sweep_values(tiny_sweep):
    rows = rcpo_jax.evaluate(tiny_sweep, num_episodes=2)
    assert [(r["member"], r["sweep"]) for r in rows] == [
        (0, {"seed": 0, "lagrange_init": 0.0}),
        (1, {"seed": 1, "lagrange_init": 2.0}),
    ]


def test_cli_eval_of_a_sweep_member_names_its_sweep_values(tiny_sweep, tmp_path, capsys):
    path = tiny_sweep.save(str(tmp_path / "sweep"))
    assert main(["eval", "--policy", path, "--member", "0", "--episodes", "1"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["member"] == 0 and out["sweep"] == {"seed": 0, "lagrange_init": 0.0}


def test_evaluation_names_the_simulator_that_ran_the_episodes(tiny_result, tmp_path, capsys):
    assert rcpo_jax.evaluate(tiny_result, num_episodes=1)["simulator"] == "jax"
    assert rcpo_jax.evaluate(tiny_result, num_episodes=1, simulator="jax")["simulator"] == "jax"
    with pytest.raises(ValueError, match="simulator: 'cartpole' is simulated in 'jax', not MJX"):
        rcpo_jax.evaluate(tiny_result, simulator="mjx")
    path = tiny_result.save(str(tmp_path / "policy"))
    assert main(["eval", "--policy", path, "--episodes", "1"]) == 0
    assert json.loads(capsys.readouterr().out)["simulator"] == "jax"
    from rcpo_jax.envs import env_class

    assert env_class("halfcheetah").simulator == "mjx"


@pytest.mark.parametrize(
    "config, hint",
    [
        ("cartpole", "Config.preset('cartpole')"),
        ("halfcheetah", "Config.preset('halfcheetah-fast')"),
        ({"env": "cartpole"}, "Config(**fields)"),
        (None, "Config(env=..., ...)"),
    ],
)
def test_train_and_sweep_say_what_they_take(config, hint):
    for call, run in (("train", rcpo_jax.train), ("sweep", rcpo_jax.sweep)):
        with pytest.raises(TypeError, match=f"config: {call} takes a rcpo_jax.Config ") as err:
            run(config, seed=[0, 1]) if call == "sweep" else run(config)
        assert hint in str(err.value)


def test_evaluate_of_bare_params_asks_for_their_config():
    with pytest.raises(ValueError, match="config: evaluate.* or a Policy"):
        rcpo_jax.evaluate({"actor": np.zeros(3)})
    with pytest.raises(ValueError, match="simulator: must be None"):
        rcpo_jax.evaluate({}, Config(), simulator="bullet")
