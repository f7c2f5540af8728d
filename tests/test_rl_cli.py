"""The train / evaluate / plot commands end to end, and the L2R reward plug-in."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from lgr2_ros.cli import main
from lgr2_ros.envs import make as make_env
from lgr2_ros.rl.core.config import make_config
from lgr2_ros.rl.core.seeds import EVAL_SEED, HELD_OUT_SEED

TINY = [
    "--set",
    "hidden=32",
    "--set",
    "layers=2",
    "--set",
    "batch_size=32",
    "--set",
    "warmup_steps=50",
    "--set",
    "eval_every_steps=100",
    "--set",
    "eval_episodes=2",
    "--no-progress",
    "--no-tensorboard",
]


def last_json(capsys) -> dict:
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])


def test_train_evaluate_plot(tmp_path: Path, capsys) -> None:
    run = tmp_path / "runs" / "reach" / "sac" / "seed1"
    exported = tmp_path / "policies" / "reach" / "sac"
    assert (
        main(
            [
                "train",
                "--task",
                "reach",
                "--algo",
                "sac",
                "--seed",
                "1",
                "--steps",
                "200",
                "--out",
                str(run),
                "--export",
                str(exported),
                *TINY,
            ]
        )
        == 0
    )
    trained = last_json(capsys)
    assert trained["seed"] == 1 and trained["steps"] >= 200 and 0.0 <= trained["success_rate"] <= 1.0
    assert (exported / "metadata.json").is_file() and (run / "checkpoint.pt").is_file()
    meta = json.loads((exported / "metadata.json").read_text())
    assert meta["obs_layout"]["gripper_pos"] == [0, 3] and meta["goal_layout"].startswith("gripper")

    assert main(["evaluate", "--policy", str(exported), "--episodes", "3", "--seed", "7"]) == 0
    evaluated = last_json(capsys)
    assert evaluated["episodes"] == 3 and 0.0 <= evaluated["success_rate"] <= 1.0
    assert main(["evaluate", "--policy", str(exported), "--episodes", "1"]) == 0
    assert last_json(capsys)["seed"] == HELD_OUT_SEED != EVAL_SEED  # not the episodes training judged on
    assert main(["evaluate", "--policy", str(exported), "--episodes", "1", "--controller-limits"]) == 0
    assert last_json(capsys)["controller_limits"] is True

    png = tmp_path / "success.png"
    assert main(["plot", str(run), "--out", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("algo", "extra", "message"),
    [("l2r", "{goal_explore_eps: 2}", "goal_explore_eps must lie in"), ("lgr2", "{k: 0}", "k=0 must lie in")],
)
def test_train_refuses_a_bad_algorithm_option(tmp_path: Path, algo: str, extra: str, message: str) -> None:
    args = ["train", "--task", "maze", "--algo", algo, "--steps", "10", "--out", str(tmp_path), *TINY]
    with pytest.raises(SystemExit, match=f"lgr2 train: {message}"):
        main([*args, "--set", f"extra={extra}"])


def test_evaluate_reports_a_broken_policy(tmp_path: Path, capsys) -> None:
    assert main(["evaluate", "--policy", str(tmp_path), "--episodes", "1"]) == 2
    assert "no metadata.json" in capsys.readouterr().err


def test_l2r_learns_from_the_language_reward() -> None:
    language = pytest.importorskip("lgr2_ros.language")
    from lgr2_ros.rl.algos.l2r import L2R

    params = {
        "task": "pick_place",
        "goal": [1.3, 0.75, 0.6],
        "tolerance": 0.05,
        "distance_weight": 0.5,
        "version": 1,
    }
    env = make_env("pick_place")
    algo = L2R(env, "pick_place", make_config("cpu", {"hidden": 16, "extra": {"reward_params": params}}), 0)
    r_phi = language.RewardFunction(language.RewardParams.from_dict(params).validated())
    rng = np.random.default_rng(0)
    ag, g = rng.uniform(0.4, 1.4, (64, 3)), rng.uniform(0.4, 1.4, (64, 3))
    np.testing.assert_allclose(algo.reward_fn(ag, g), r_phi(ag, g))
    # the shaped r_phi differs from the sparse task reward, so the plug-in is really in use
    assert not np.allclose(algo.reward_fn(ag, g), env.unwrapped.compute_reward(ag, g, {}))
    assert algo.replay.reward_fn is algo.reward_fn
    assert algo.metadata({})["reward_params"]["distance_weight"] == 0.5


def test_evaluation_on_a_given_goal() -> None:
    from lgr2_ros.envs.experts import make_expert
    from lgr2_ros.rl.core.evaluation import evaluate

    class Recording:
        """The scripted expert, remembering the goals it was shown."""

        def __init__(self) -> None:
            self.expert, self.goals = make_expert(env), []

        def reset(self) -> None:
            self.expert.reset()

        def act(self, obs: dict) -> np.ndarray:
            self.goals.append(obs["desired_goal"].copy())
            return self.expert.act(obs)

    env = make_env("reach")
    goal = np.array([1.25, 0.7, 0.55])
    policy = Recording()
    assert evaluate(env, policy, 3, seed=0, options={"goal": goal})["success_rate"] == 1.0
    np.testing.assert_allclose(np.array(policy.goals), np.tile(goal, (len(policy.goals), 1)))


def test_steps_run_whole_episodes_up_to_the_one_that_reaches_them(tmp_path: Path, capsys) -> None:
    argv = ["train", "--task", "pick_place", "--algo", "sac", "--steps", "100", "--out", str(tmp_path), *TINY]
    assert main(argv) == 0  # 49-step episodes, two a cycle: 3 episodes, not 2 cycles (196)
    trained = last_json(capsys)
    assert (trained["steps"], trained["total_steps"]) == (147, 100)
    meta = json.loads((tmp_path / "policy" / "metadata.json").read_text())
    assert meta["training_steps"] == 147


def test_evaluate_names_the_policy_that_ran(capsys) -> None:
    import hashlib

    from lgr2_ros.graph.defaults import GraphChoices, graph_params
    from lgr2_ros.rl.core.records import policy_identity

    folder = Path(__file__).resolve().parent.parent / "policies" / "reach" / "sac"
    sha = hashlib.sha256((folder / "metadata.json").read_bytes()).hexdigest()
    assert main(["evaluate", "--policy", str(folder), "--episodes", "1"]) == 0
    out = last_json(capsys)
    assert (out["policy"], out["algorithm"], out["policy_sha256"]) == (str(folder), "sac", sha)
    assert policy_identity(folder) == {"policy": str(folder), "algorithm": "sac", "policy_sha256": sha}
    assert policy_identity("expert") == {"policy": "expert", "algorithm": "expert", "policy_sha256": None}
    # the evaluate node of a bringup is told the policy planner and controller run
    nodes = graph_params(GraphChoices(task="pick_place", policy="policies/pick_place/lgr2", evaluate=1))
    assert nodes["evaluate"]["policy"] == nodes["planner"]["policy"] == "policies/pick_place/lgr2"
    assert "policy" not in graph_params(GraphChoices(evaluate=1))["evaluate"]  # the node's default
