"""DAC (Kostrikov et al. 2019): off-policy adversarial imitation of the one demonstration, SAC inside.

A discriminator D(s, g*, a) separates demonstration transitions (label 1) from the agent's
own (label 0), regularised by a gradient penalty on points interpolated between the two
(coefficient ``gp_weight``, target norm 1). The actor-critic is SAC on the reward
log D - log(1 - D), which is D's logit, recomputed with the current D for every batch.

Absorbing states: the observation carries one more coordinate, 0 for real states and 1
for the absorbing state. An episode that *terminates* ends in a transition to the
absorbing state, which then loops on itself with a zero action, so the discriminator
decides what ending costs or earns; an episode cut by the time limit bootstraps as usual.
Our tasks only truncate, so in training the flag stays 0 and the export folds it into the
actor's first-layer bias: the deployed policy is a plain flat policy.
"""

from __future__ import annotations

import dataclasses
import itertools
from pathlib import Path
from typing import ClassVar

import gymnasium as gym
import numpy as np
import torch
import torch.nn.functional as nnf
from torch import nn

from lgr2_ros.rl.algos.base import Algorithm
from lgr2_ros.rl.algos.demos import collect_demonstrations, demonstration_metadata, demonstration_weights
from lgr2_ros.rl.algos.options import DACOptions
from lgr2_ros.rl.core import policy_io
from lgr2_ros.rl.core.config import Config
from lgr2_ros.rl.core.obs_encoding import ObsEncoding
from lgr2_ros.rl.core.replay import Batch
from lgr2_ros.rl.core.sac import METRICS, SACAgent

DISC_METRICS = ("disc_loss", "disc_gp", "disc_expert_acc", "disc_policy_acc", "reward_mean")


def with_absorbing(obs: np.ndarray, terminated: bool) -> tuple[np.ndarray, np.ndarray]:
    """Observations (L+1, d) of one episode -> (states, next states) with the absorbing flag.

    Without termination: the L transitions s_t -> s_{t+1}, flag 0. With it, the last
    transition goes to the absorbing state (zeros, flag 1) and one absorbing -> absorbing
    transition is added (L+1 transitions).
    """
    flagged = np.concatenate([obs, np.zeros((obs.shape[0], 1), obs.dtype)], axis=1)
    states, nexts = flagged[:-1], flagged[1:].copy()
    if not terminated:
        return states, nexts
    absorbing = np.zeros((1, flagged.shape[1]), obs.dtype)
    absorbing[0, -1] = 1.0
    nexts[-1] = absorbing[0]
    return np.concatenate([states, absorbing]), np.concatenate([nexts, absorbing])


class TransitionReplay:
    """A ring buffer of single transitions (DAC does not relabel goals: its reward is D's)."""

    def __init__(self, capacity: int, obs_dim: int, goal_dim: int, act_dim: int) -> None:
        self.capacity = max(1, capacity)
        self.obs = np.zeros((self.capacity, obs_dim), np.float32)
        self.next_obs = np.zeros((self.capacity, obs_dim), np.float32)
        self.goal = np.zeros((self.capacity, goal_dim), np.float32)
        self.action = np.zeros((self.capacity, act_dim), np.float32)
        self.size = 0
        self.next = 0

    def add(self, obs: np.ndarray, goal: np.ndarray, action: np.ndarray, next_obs: np.ndarray) -> None:
        idx = (self.next + np.arange(obs.shape[0])) % self.capacity
        self.obs[idx], self.goal[idx], self.action[idx], self.next_obs[idx] = obs, goal, action, next_obs
        self.next = int((self.next + obs.shape[0]) % self.capacity)
        self.size = min(self.size + obs.shape[0], self.capacity)

    def sample(self, batch_size: int, rng: np.random.Generator) -> Batch:
        i = rng.integers(0, self.size, batch_size)
        none = np.full(batch_size, -1)
        return Batch(
            self.obs[i],
            self.goal[i],
            self.action[i],
            np.zeros(batch_size, np.float32),
            self.next_obs[i],
            none,
            none,
            none,
        )

    def state_dict(self) -> dict:
        n = self.size
        return {
            "obs": self.obs[:n].copy(),
            "next_obs": self.next_obs[:n].copy(),
            "goal": self.goal[:n].copy(),
            "action": self.action[:n].copy(),
            "size": n,
            "next": self.next,
        }

    def load_state_dict(self, state: dict) -> None:
        n = int(state["size"])
        for name in ("obs", "next_obs", "goal", "action"):
            getattr(self, name)[:n] = state[name]
        self.size, self.next = n, int(state["next"])


class Discriminator(nn.Module):
    """D(s, g*, a) as a logit: a tanh MLP (smooth, so the gradient penalty is well defined)."""

    def __init__(self, in_dim: int, hidden: int, layers: int) -> None:
        super().__init__()
        dims = [in_dim] + [hidden] * layers
        self.net = nn.Sequential(
            *[m for a, b in itertools.pairwise(dims) for m in (nn.Linear(a, b), nn.Tanh())],
            nn.Linear(dims[-1], 1),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x).squeeze(-1)


class DAC(Algorithm):
    name: ClassVar[str] = "dac"
    Options: ClassVar[type] = DACOptions

    def __init__(self, env: gym.Env, task: str, cfg: Config, seed: int) -> None:
        super().__init__(env, task, cfg, seed)
        self.gp_weight = float(self.opts.gp_weight)
        self.rng = np.random.default_rng(seed)
        # Observations are encoded once, when stored: the absorbing state is all zeros *after* the
        # encoding (a zero wall grid is no layout), so the agent itself sees them as they come.
        self.encoding = ObsEncoding(cfg.obs_encoding, self.obs_dim)
        state_dim = self.encoding.dim + 1
        # D's logit is an unbounded reward: no [-1/(1-gamma), 0] target clip.
        self.agent = SACAgent(
            state_dim,
            self.goal_dim,
            self.act_dim,
            dataclasses.replace(cfg, clip_target=False, obs_encoding="raw"),
            self.act_low,
            self.act_high,
        )
        self.replay = TransitionReplay(cfg.buffer_size, state_dim, self.goal_dim, self.act_dim)
        self.demo_episodes = collect_demonstrations(env, max(1, cfg.demo_episodes), seed)
        n_demo = sum(d.steps + 1 for d in self.demo_episodes)
        self.expert = TransitionReplay(n_demo, state_dim, self.goal_dim, self.act_dim)
        for d in self.demo_episodes:
            s, s2 = with_absorbing(self.encoding(d.obs), terminated=False)
            self.expert.add(s, d.goal, d.action, s2)
            self.agent.update_normalizers(s, np.concatenate([d.goal, d.ag]))
        self.disc = Discriminator(state_dim + self.goal_dim + self.act_dim, cfg.hidden, 2)
        self.disc_opt = torch.optim.Adam(self.disc.parameters(), lr=cfg.critic_lr)

    @property
    def updates(self) -> int:
        return self.agent.updates

    # ---- acting -----------------------------------------------------------------------------------
    def flagged(self, obs: np.ndarray) -> np.ndarray:
        """Raw observations -> the agent's states: encoded, absorbing flag 0."""
        enc = self.encoding(obs)
        return np.concatenate([enc, np.zeros((*enc.shape[:-1], 1), enc.dtype)], axis=-1)

    def collect_episode(self, env: gym.Env, seed: int, random_actions: bool) -> dict[str, float]:
        obs, _ = env.reset(seed=seed)
        cfg = self.cfg
        o, g, a, total, info, terminated = [obs["observation"]], [], [], 0.0, {}, False
        while True:
            if random_actions or self.rng.random() < cfg.random_eps:
                action = self.rng.uniform(self.act_low, self.act_high)
            else:
                action = self.agent.act(self.flagged(obs["observation"])[None], obs["desired_goal"][None])[0]
            g.append(obs["desired_goal"])
            obs, reward, terminated, truncated, info = env.step(action.astype(np.float32))
            o.append(obs["observation"])
            a.append(action)
            total += float(reward)
            if terminated or truncated:
                break
        s, s2 = with_absorbing(self.encoding(np.asarray(o, np.float32)), bool(terminated))
        goal, action = np.asarray(g, np.float32), np.asarray(a, np.float32)
        if terminated:
            goal = np.concatenate([goal, goal[-1:]])
            action = np.concatenate([action, np.zeros((1, self.act_dim), np.float32)])
        self.replay.add(s, goal, action, s2)
        self.agent.update_normalizers(s, goal)
        return {"steps": len(a), "success": float(info.get("is_success", 0.0)), "return": total}

    # ---- learning ---------------------------------------------------------------------------------
    def _disc_inputs(self, b: Batch) -> torch.Tensor:
        return torch.cat([self.agent.inputs(b.obs, b.goal), self.agent.unit_action(b.action)], dim=-1)

    def discriminator_step(self, policy: Batch, expert: Batch) -> torch.Tensor:
        xp, xe = self._disc_inputs(policy), self._disc_inputs(expert)
        lp, le = self.disc(xp), self.disc(xe)
        loss = nnf.binary_cross_entropy_with_logits(
            le, torch.ones_like(le)
        ) + nnf.binary_cross_entropy_with_logits(lp, torch.zeros_like(lp))
        eps = torch.rand(xp.shape[0], 1)
        mix = (eps * xe + (1 - eps) * xp).requires_grad_(True)
        (grad,) = torch.autograd.grad(self.disc(mix).sum(), mix, create_graph=True)
        gp = (grad.norm(dim=-1) - 1.0).pow(2).mean()
        self.disc_opt.zero_grad(set_to_none=True)
        (loss + self.gp_weight * gp).backward()
        self.disc_opt.step()
        return torch.stack([loss.detach(), gp.detach(), (le > 0).float().mean(), (lp < 0).float().mean()])

    @torch.no_grad()
    def reward(self, b: Batch) -> np.ndarray:
        """log D - log(1 - D), i.e. D's logit, under the current discriminator."""
        return self.disc(self._disc_inputs(b)).numpy().astype(np.float32)

    def update(self, n: int) -> dict[str, float]:
        if n <= 0 or self.replay.size == 0:
            return {}
        sac_total, disc_total = torch.zeros(len(METRICS)), torch.zeros(len(DISC_METRICS))
        for _ in range(n):
            policy = self.replay.sample(self.cfg.batch_size, self.rng)
            expert = self.expert.sample(self.cfg.batch_size, self.rng)
            d = self.discriminator_step(policy, expert)
            policy.reward = self.reward(policy)
            sac_total += self.agent.update(policy)
            disc_total += torch.cat([d, torch.tensor([float(policy.reward.mean())])])
        out = {f"train/{k}": v for k, v in zip(METRICS, (sac_total / n).tolist(), strict=True)}
        return out | {f"train/{k}": v for k, v in zip(DISC_METRICS, (disc_total / n).tolist(), strict=True)}

    def eval_policy(self) -> DACPolicy:
        return DACPolicy(self)

    # ---- state ------------------------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {
            "agent": self.agent.state_dict(),
            "replay": self.replay.state_dict(),
            "disc": self.disc.state_dict(),
            "disc_opt": self.disc_opt.state_dict(),
            "rng": self.rng.bit_generator.state,
        }

    def load_state_dict(self, state: dict) -> None:
        self.agent.load_state_dict(state["agent"])
        self.replay.load_state_dict(state["replay"])
        self.disc.load_state_dict(state["disc"])
        self.disc_opt.load_state_dict(state["disc_opt"])
        self.rng.bit_generator.state = state["rng"]

    # ---- export -----------------------------------------------------------------------------------
    def folded_actor(self) -> tuple[dict[str, torch.Tensor], np.ndarray, np.ndarray]:
        """The actor without the absorbing-flag input (flag 0 folded into the first bias), and the
        observation normaliser statistics without the flag."""
        a, f = self.agent, self.agent.obs_dim - 1
        state = {k: v.detach().clone() for k, v in a.actor.state_dict().items()}
        flag = float(
            np.clip((0.0 - a.obs_norm.mean[f]) / a.obs_norm.std[f], -self.cfg.norm_clip, self.cfg.norm_clip)
        )
        w = state["trunk.0.weight"]
        state["trunk.0.bias"] = state["trunk.0.bias"] + flag * w[:, f]
        state["trunk.0.weight"] = torch.cat([w[:, :f], w[:, f + 1 :]], dim=1)
        keep = np.arange(a.obs_dim) != f
        return state, a.obs_norm.mean[keep], a.obs_norm.std[keep]

    def export(self, folder: Path, info: dict) -> Path:
        a, cfg = self.agent, self.cfg
        state, obs_mean, obs_std = self.folded_actor()
        meta = {
            **self.task_metadata(),
            "network": {"hidden": cfg.hidden, "layers": cfg.layers, "activation": cfg.activation},
            "obs_encoding": self.encoding.name,
            "normalizer": {
                "obs_mean": obs_mean.tolist(),
                "obs_std": obs_std.tolist(),
                "goal_mean": a.goal_norm.mean.tolist(),
                "goal_std": a.goal_norm.std.tolist(),
                "clip": cfg.norm_clip,
                "clip_obs": cfg.clip_obs,
            },
            "action_scale": a.action_scale.tolist(),
            "action_bias": a.action_bias.tolist(),
            "k": 1,
            "horizon": int(self.env.spec.max_episode_steps),
            "preset": cfg.preset,
            "seed": self.seed,
            "demonstration": demonstration_metadata(self.demo_episodes, cfg.demo_start_prob),
            **info,
        }
        return policy_io.write_policy_folder(
            folder, meta, {"actor": state, **demonstration_weights(self.demo_episodes)}
        )


class DACPolicy:
    """The live DAC actor for evaluation: appends the absorbing flag 0 to each observation."""

    def __init__(self, dac: DAC) -> None:
        self.dac = dac

    def reset(self) -> None:
        """Stateless between steps."""

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        o = self.dac.flagged(obs["observation"])[None]
        return self.dac.agent.act(o, obs["desired_goal"][None], deterministic=True)[0]
