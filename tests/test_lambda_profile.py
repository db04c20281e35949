"""The lambda profile's two cost measures, its front at the limit, and several learned rules."""

import dataclasses
import json
import os

import numpy as np
import pytest

import rcpo_jax
from rcpo_jax import Config
from rcpo_jax.lambda_profile import LambdaProfile, front_at_limit, last_tenth_mean

# Issue 26's table (halfcheetah-fast, 500k steps, limit 0.25): fixed lambda, evaluation
# return, evaluation torque, training torque over the last 10% of updates.
LAMBDAS = [0.12, 0.15, 0.2, 0.3]
RETURNS = [3709.0, 3255.0, 2831.0, 2391.0]
EVAL = [0.278, 0.231, 0.190, 0.149]
TRAIN = [0.367, 0.317, 0.276, 0.238]


def test_front_at_limit_interpolates_the_bracketing_pair_by_hand():
    # Training measure: 0.2 (0.276) and 0.3 (0.238) bracket 0.25; share (0.25 - 0.276) /
    # (0.238 - 0.276) = 0.6842105, so 2831 - 0.6842105 * 440 = 2529.947 (the 2,530).
    train = front_at_limit(LAMBDAS, TRAIN, RETURNS, 0.25)
    assert train["lambdas"] == [0.2, 0.3]
    assert train["return"] == pytest.approx(2529.947368, abs=1e-5)
    # Evaluation: 0.12 (0.278) and 0.15 (0.231); share 0.028 / 0.047 = 0.5957447, so
    # 3709 - 0.5957447 * 454 = 3438.532 (the "about 3,430").
    ev = front_at_limit(LAMBDAS, EVAL, RETURNS, 0.25)
    assert ev["lambdas"] == [0.12, 0.15] and ev["return"] == pytest.approx(3438.531915, abs=1e-5)
    assert 2286.0 / train["return"] == pytest.approx(0.9036, abs=1e-4)  # RCPO's 90%
    # The order given does not matter: the means are joined in lambda order.
    shuffled = front_at_limit(LAMBDAS[::-1], TRAIN[::-1], RETURNS[::-1], 0.25)
    assert shuffled == train
    # Not bracketed: every cost above (or below) the limit.
    assert front_at_limit(LAMBDAS, EVAL, RETURNS, 0.1) is None
    assert front_at_limit(LAMBDAS, EVAL, RETURNS, 0.3) is None
    assert front_at_limit([0.1], [0.25], [5.0], 0.25) is None  # one point is no bracket
    # A point exactly at the limit gives its own return.
    assert (
        front_at_limit([0, 1, 2], [3.0, 2.0, 1.0], [30.0, 20.0, 10.0], 2.0)["return"] == 30.0 - 10
    )
    # A noisy front crossing twice: 0->1 gives 25, 2->3 gives 12; the higher is taken.
    noisy = front_at_limit([0, 1, 2, 3], [3.0, 1.0, 3.0, 1.0], [30.0, 20.0, 14.0, 10.0], 2.0)
    assert noisy == {"return": 25.0, "lambdas": [0.0, 1.0]}


def test_last_tenth_mean_skips_updates_without_an_estimate():
    values = np.array(
        [
            [9.0] * 18 + [1.0, 3.0],  # 20 updates: the last 2
            [9.0] * 18 + [np.nan, 4.0],  # one without an estimate
            [9.0] * 18 + [np.nan, np.nan],  # none: undefined
        ]
    )
    out = last_tenth_mean(values)
    assert out[0] == 2.0 and out[1] == 4.0 and np.isnan(out[2])
    assert last_tenth_mean(np.array([[5.0, 7.0]]))[0] == 7.0  # at least one update


# test_pid's profile config (the same program: one compilation when both run in a process).
SMALL = Config(total_timesteps=8 * 32 * 12, num_envs=8, num_steps=32, cost_limit=-1.0)
RULES = {
    "RCPO lr=0.05": {"lagrange_lr": 0.05},
    "RCPO lr=0.5": {"lagrange_lr": 0.5},
    "RCPO from 1": {"lagrange_lr": 0.05, "lagrange_init": 1.0},
    "PID": {"lagrange_lr": 0.05, "pid_kp": 0.5},
}


@pytest.mark.timeout(300)
def test_tiny_cartpole_profile_keeps_both_measures_of_several_rules(tmp_path):
    prof = rcpo_jax.profile(SMALL, [0.0, 1.0], seeds=1, learned=RULES, eval_episodes=2)
    result = prof.result
    # The program's config as it trained (the JSON's record): "auto" resolved.
    assert SMALL.mjx_impl == "auto" and prof.programs[0]["config"]["mjx_impl"] == "jax"
    assert (
        prof.rules == ["fixed", "fixed", *RULES] and prof.kinds == ["fixed"] * 2 + ["learned"] * 4
    )
    # One program: the rules' traced fields are sweep axes, fixed members with zero gains.
    assert result.axes["lagrange_lr"] == [0.0, 0.0, 0.05, 0.5, 0.05, 0.05]
    assert result.axes["pid_kp"] == [0.0] * 5 + [0.5]
    assert result.axes["lagrange_init"] == [0.0, 1.0, 0.0, 0.0, 1.0, 0.0]
    lam = result.metrics["lagrange_multiplier"]
    np.testing.assert_array_equal(lam[0], 0.0)
    np.testing.assert_array_equal(lam[1], 1.0)
    assert prof.lambdas[2:] == [float(x) for x in lam[2:, -1]]
    # Training measure: the multiplier's C (the `constraint` metric), last 10% = 1 update.
    c = result.metrics["constraint"]
    assert c.shape == (6, 12)
    np.testing.assert_allclose(prof.train_costs, c[:, -1], rtol=1e-6)
    # Evaluation measure: the deterministic evaluation's cost per step.
    stats = rcpo_jax.evaluate(result, num_episodes=2)
    np.testing.assert_allclose(prof.eval_costs, [s["cost_per_step_mean"] for s in stats])
    np.testing.assert_allclose(prof.returns, [s["return_mean"] for s in stats])
    np.testing.assert_allclose(prof.return_stds, [s["return_std"] for s in stats])
    # Beside it, the same starts with sampled actions (the policy as trained).
    sampled = rcpo_jax.evaluate(result, num_episodes=2, deterministic=False)
    np.testing.assert_allclose(prof.sampled_returns, [s["return_mean"] for s in sampled])
    np.testing.assert_allclose(prof.sampled_costs, [s["cost_per_step_mean"] for s in sampled])
    assert not np.allclose(prof.sampled_costs, prof.eval_costs)  # another policy's episodes
    for i, row in enumerate(prof.rows()):
        assert (row["return_std"], row["sampled_return"], row["sampled_cost"]) == pytest.approx(
            (prof.return_stds[i], prof.sampled_returns[i], prof.sampled_costs[i])
        )
    means = prof.means()
    assert [m["sampled_return"] for m in means] == pytest.approx(list(prof.sampled_returns))
    assert "return_std" not in means[0]
    assert [m["rule"] for m in means] == ["fixed", "fixed", *RULES]
    for measure, costs in (("train", prof.train_costs), ("eval", prof.eval_costs)):
        front = front_at_limit([0.0, 1.0], costs[:2], prof.returns[:2], -1.0)
        assert prof.front()[measure] == front
        assert [m[f"{measure}_cost"] for m in means] == pytest.approx(list(costs))
        for row in prof.rows()[2:] + means[2:]:
            share = row[f"fraction_of_front_{measure}"]
            assert share == (
                None if front is None else pytest.approx(row["return"] / front["return"])
            )
    path = prof.plot(str(tmp_path / "profile.png"))
    assert os.path.getsize(path) > 20_000
    data = json.loads(json.dumps(prof.to_json()))
    assert data["front_at_limit"] == json.loads(json.dumps(prof.front()))


def _profile(rules, lambdas, returns, train, evals, advantage="penalized"):
    config = SMALL.replace(advantage=advantage)
    program = {"config": config.to_dict(), "rules": sorted(set(rules))}
    return LambdaProfile(config, rules, lambdas, [0] * len(rules), np.array(returns),
                         np.array(evals), np.array(train), -1.0, None, [program])  # fmt: skip


def test_ppo_lag_merges_beside_the_front_of_the_first_program(tmp_path):
    # Fixed lambdas 0 and 1 bracket the limit -1 at costs 0 / -2 (train) and -0.5 / -1.5
    # (eval): the front is 150 on both (halfway in train; 0.5 of the way in eval).
    rcpo = _profile(["fixed", "fixed", "RCPO"], [0.0, 1.0, 0.4], [200.0, 100.0, 120.0],
                    [0.0, -2.0, -1.2], [-0.5, -1.5, -1.3])  # fmt: skip
    lag = _profile(["PPO-Lag"], [0.7], [135.0], [-0.9], [-1.1], advantage="cost_critic")
    both = rcpo.merge(lag)
    assert both.rules == ["fixed", "fixed", "RCPO", "PPO-Lag"] and both.result is None
    assert [p["config"]["advantage"] for p in both.programs] == ["penalized", "cost_critic"]
    assert both.front()["train"] == {"return": 150.0, "lambdas": [0.0, 1.0]}
    assert both.front()["eval"] == {"return": 150.0, "lambdas": [0.0, 1.0]}
    rows = {m["rule"]: m for m in both.means()}
    assert rows["PPO-Lag"]["fraction_of_front_train"] == pytest.approx(0.9)
    assert rows["RCPO"]["fraction_of_front_eval"] == pytest.approx(0.8)
    # -0.9 is over the limit -1 in training, -1.1 under it in evaluation.
    assert rows["PPO-Lag"]["meets_limit_train"] is False and rows["PPO-Lag"]["meets_limit_eval"]
    assert rows["RCPO"]["train_cost"] == -1.2
    # At the member's own cost: RCPO's -1.2 in training is 0.6 of the way from 0 to -2 (the
    # front 140 there), its -1.3 in evaluation 0.8 of the way from -0.5 to -1.5 (120): on the
    # evaluation's front, with budget left; PPO-Lag's -0.9 / -1.1 give 155 / 140.
    assert rows["RCPO"]["fraction_of_front_at_own_cost_train"] == pytest.approx(120 / 140)
    assert rows["RCPO"]["fraction_of_front_at_own_cost_eval"] == pytest.approx(1.0)
    assert rows["PPO-Lag"]["fraction_of_front_at_own_cost_train"] == pytest.approx(135 / 155)
    assert rows["PPO-Lag"]["fraction_of_front_at_own_cost_eval"] == pytest.approx(135 / 140)
    member = both.rows()[2]  # one seed: the member's row says the same as its rule's mean
    assert member["fraction_of_front_at_own_cost_train"] == pytest.approx(120 / 140)
    assert os.path.getsize(both.plot(str(tmp_path / "merged.png"))) > 20_000
    assert both.sampled_returns is None and "sampled_return" not in both.rows()[0]
    # The sampled evaluation and the episodes' spread merge where both profiles have them.
    extra = {"return_stds": [1.0, 2.0, 3.0], "sampled_returns": [190.0, 90.0, 110.0],
             "sampled_costs": [0.1, -1.9, -1.1]}  # fmt: skip
    lag_extra = {"return_stds": [4.0], "sampled_returns": [130.0], "sampled_costs": [-0.8]}
    both = dataclasses.replace(rcpo, **{k: np.array(v) for k, v in extra.items()}).merge(
        dataclasses.replace(lag, **{k: np.array(v) for k, v in lag_extra.items()})
    )
    np.testing.assert_array_equal(both.sampled_returns, [190.0, 90.0, 110.0, 130.0])
    assert both.rows()[3]["return_std"] == 4.0 and both.means()[3]["sampled_cost"] == -0.8
    with pytest.raises(ValueError, match="both profiles have fixed lambdas"):
        rcpo.merge(rcpo)
    with pytest.raises(ValueError, match="rule 'PPO-Lag' is in both"):
        lag.merge(lag)
    with pytest.raises(ValueError, match="share env and cost limit"):
        rcpo.merge(dataclasses.replace(lag, cost_limit=0.0))
    # A profile whose multiplier read the deployed policy's C says so, and does not merge with
    # one that read the training rollouts'.
    deployed = dataclasses.replace(lag, config=lag.config.replace(constraint_policy="deployed"))
    assert "constraint_policy='deployed'" in deployed.to_json()["measures"]["train"]
    assert rcpo.to_json()["measures"]["train"].startswith("training rollouts' C")
    with pytest.raises(ValueError, match="must bind the same policy"):
        rcpo.merge(deployed)


def test_profile_rules_are_checked_before_compiling():
    with pytest.raises(ValueError, match="rule 'flat' learns nothing"):
        rcpo_jax.profile(SMALL, [0.0], learned={"flat": {"lagrange_init": 1.0}})
    with pytest.raises(ValueError, match="sets 'seed', which the profile sets itself"):
        rcpo_jax.profile(SMALL, [0.0], learned={"r": {"seed": 3, "lagrange_lr": 0.1}})
    with pytest.raises(ValueError, match="not a Config field"):
        rcpo_jax.profile(SMALL, [0.0], learned={"r": {"lagrange_rate": 0.1}})
    with pytest.raises(ValueError, match="each rule is a name"):
        rcpo_jax.profile(SMALL, [0.0], learned={"fixed": {"lagrange_lr": 0.1}})
    with pytest.raises(ValueError, match="'advantage', which is static"):
        rcpo_jax.profile(SMALL, [0.0], learned={"PPO-Lag": {"advantage": "cost_critic"}})
    with pytest.raises(ValueError, match="lambdas: must be a non-empty list"):
        rcpo_jax.profile(SMALL, [], learned=False)
