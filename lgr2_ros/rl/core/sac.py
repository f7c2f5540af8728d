"""Goal-conditioned SAC: tanh-Gaussian actor, fused twin critics, polyak targets.

The default ``fused`` update computes the critic, actor (+ behaviour cloning) and
temperature losses from one forward pass and takes one backward pass and one Adam step
over all parameters (the actor's Q-term goes through the critic with detached weights,
so each loss still reaches only its own parameters; the actor sees the critic from
before this step's critic update, a one-step lag that costs nothing measurable). The
``sequential`` mode is the textbook order (critic step, then actor step on the updated
critic), kept for comparison. Metrics stay torch tensors: nothing in the update calls
``.item()``, so there is no host sync per step.

``update_threads: 2`` runs the fused update's two halves at once, a chunk of updates at a time
(``_SplitUpdate``): the critic halves on the calling thread, the TD targets' next actions and
the actor halves on a helper thread, exchanging weights when a chunk starts; a chunk of one is
the fused update's arithmetic, with the noise from a generator of the agent's own.
"""

from __future__ import annotations

import contextlib
import copy
import itertools
from concurrent.futures import Future, ThreadPoolExecutor

import numpy as np
import torch

from lgr2_ros.rl.core.config import Config
from lgr2_ros.rl.core.networks import EnsembleCritic, TanhGaussianActor
from lgr2_ros.rl.core.normalizer import Normalizer
from lgr2_ros.rl.core.obs_encoding import ObsEncoding
from lgr2_ros.rl.core.replay import Batch

METRICS = ("critic_loss", "actor_loss", "alpha", "q_mean", "entropy", "bc_loss", "bc_fraction")


def _metrics(critic_loss, actor_loss, alpha, q, logp, bc_loss, bc_fraction) -> torch.Tensor:
    """One detached tensor in METRICS order: read once per cycle, never ``.item()`` per update."""
    return torch.stack(
        [
            critic_loss.detach(),
            actor_loss.detach(),
            alpha,
            q.detach().mean(),
            -logp.detach().mean(),
            bc_loss.detach(),
            bc_fraction,
        ]
    )


def _n_demo(demo: Batch | None) -> int:
    return 0 if demo is None else demo.obs.shape[0]


def _td_loss(q: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """Half the squared TD error, mean over the batch, summed over the critics."""
    return 0.5 * (q - y).pow(2).mean(1).sum()


def _adam(params, lrs: list[float], impl: str) -> torch.optim.Adam:
    groups = [{"params": list(p), "lr": lr} for p, lr in zip(params, lrs, strict=True)]
    kwargs = {"fused": {"fused": True}, "foreach": {"foreach": True}, "single": {"foreach": False}}
    if impl not in kwargs:
        raise ValueError(f"unknown optimizer_impl {impl!r}")
    return torch.optim.Adam(groups, **kwargs[impl])


class Acting:
    """Actions from raw observations: encoding, clipping, normalisers, actor, action box. The agent
    is one; an ``ActingCopy`` is another, with its own weights and noise, for a collector thread."""

    cfg: Config
    encoding: ObsEncoding
    obs_norm: Normalizer
    goal_norm: Normalizer
    actor: TanhGaussianActor
    action_scale: np.ndarray
    action_bias: np.ndarray
    generator: torch.Generator | None = None  # None: torch's global generator

    def inputs(self, obs: np.ndarray | torch.Tensor, goal: np.ndarray | torch.Tensor) -> torch.Tensor:
        """Network input for batches of raw obs and goals (arrays or tensors): encoded, clipped,
        normalised, joined."""
        obs = torch.as_tensor(self.encoding(obs), dtype=torch.float32)
        obs = obs.clamp(-self.cfg.clip_obs, self.cfg.clip_obs)
        goal = torch.as_tensor(goal, dtype=torch.float32).clamp(-self.cfg.clip_obs, self.cfg.clip_obs)
        return torch.cat([self.obs_norm.normalize(obs), self.goal_norm.normalize(goal)], dim=-1)

    @torch.inference_mode()
    def act(self, obs: np.ndarray, goal: np.ndarray, deterministic: bool = False) -> np.ndarray:
        """Batched actions (N, act_dim) for obs (N, obs_dim) and goals (N, goal_dim), in env units."""
        x = self.inputs(obs, goal)
        a = self.actor.deterministic(x) if deterministic else self.actor.sample(x, self.generator)
        return a.double().numpy() * self.action_scale + self.action_bias


class ActingCopy(Acting):
    """A private copy of an agent's actor and normalisers that acts while the agent updates (the
    trainer's collector thread). Its exploration noise comes from its own generator (seeded with
    ``seed``), so acting never draws from the stream the updates use; ``sync`` refreshes it in place."""

    def __init__(self, agent: SACAgent, seed: int) -> None:
        self.agent = agent
        self.cfg, self.encoding = agent.cfg, agent.encoding
        self.action_scale, self.action_bias = agent.action_scale, agent.action_bias
        self.actor = copy.deepcopy(agent.actor).requires_grad_(False)
        self.obs_norm, self.goal_norm = copy.deepcopy(agent.obs_norm), copy.deepcopy(agent.goal_norm)
        self.generator = torch.Generator().manual_seed(seed)
        self._pairs = (list(self.actor.parameters()), list(agent.actor.parameters()))
        self.sync()

    @torch.no_grad()
    def sync(self) -> None:
        """Take the agent's current actor weights and normaliser statistics (while it is not updating)."""
        torch._foreach_copy_(*self._pairs)
        self.obs_norm.load_state_dict(self.agent.obs_norm.state_dict())
        self.goal_norm.load_state_dict(self.agent.goal_norm.state_dict())


class SACAgent(Acting):
    """SAC on inputs [normalised obs, normalised goal]; actions in the env's box."""

    def __init__(
        self,
        obs_dim: int,
        goal_dim: int,
        act_dim: int,
        cfg: Config,
        action_low: np.ndarray | None = None,
        action_high: np.ndarray | None = None,
        reward_low: float | None = -1.0,
        return_low: float | None = None,
    ) -> None:
        """``reward_low``: the most negative reward of one step (-1 for the sparse rewards, -k for
        k summed lower-level rewards); TD targets are clipped to [reward_low / (1 - gamma), 0]
        with ``clip_target``, and None leaves them unclipped below. ``return_low`` replaces that
        floor where a finite horizon bounds the return more tightly (HAC's [-H, 0])."""
        self.cfg = cfg
        self.obs_dim, self.goal_dim, self.act_dim = obs_dim, goal_dim, act_dim
        low = np.full(act_dim, -1.0) if action_low is None else np.asarray(action_low, np.float64)
        high = np.full(act_dim, 1.0) if action_high is None else np.asarray(action_high, np.float64)
        self.action_scale, self.action_bias = (high - low) / 2.0, (high + low) / 2.0
        self.encoding = ObsEncoding(cfg.obs_encoding, obs_dim)
        self.obs_norm = Normalizer(self.encoding.dim, cfg.norm_eps, cfg.norm_clip)
        self.goal_norm = Normalizer(goal_dim, cfg.norm_eps, cfg.norm_clip)
        in_dim = self.encoding.dim + goal_dim
        self.actor = TanhGaussianActor(in_dim, act_dim, cfg.hidden, cfg.layers, cfg.activation)
        self.critic = EnsembleCritic(in_dim + act_dim, cfg.hidden, cfg.layers, 2, cfg.activation)
        self.critic_target = EnsembleCritic(in_dim + act_dim, cfg.hidden, cfg.layers, 2, cfg.activation)
        self.critic_target.load_state_dict(self.critic.state_dict())
        self.critic_target.requires_grad_(False)
        self.log_alpha = torch.tensor(float(np.log(cfg.alpha)), requires_grad=cfg.learn_alpha)
        self.target_entropy = float(-act_dim if cfg.target_entropy is None else cfg.target_entropy)
        actor_p, critic_p = list(self.actor.parameters()), list(self.critic.parameters())
        alpha_p = [self.log_alpha] if cfg.learn_alpha else []
        self._split: _SplitUpdate | None = None
        if cfg.update_threads not in (1, 2):
            raise ValueError(f"update_threads must be 1 or 2, got {cfg.update_threads!r}")
        if cfg.update_threads == 2:
            if cfg.update_mode != "fused":
                raise ValueError("update_threads 2 splits the fused update; it needs update_mode fused")
            actor_groups = [(actor_p, cfg.actor_lr)] + ([(alpha_p, cfg.alpha_lr)] if alpha_p else [])
            self.optimizers = [
                _adam([critic_p], [cfg.critic_lr], cfg.optimizer_impl),
                _adam([g for g, _ in actor_groups], [lr for _, lr in actor_groups], cfg.optimizer_impl),
            ]
        elif cfg.update_mode == "fused":
            groups = [(actor_p, cfg.actor_lr), (critic_p, cfg.critic_lr)]
            groups += [(alpha_p, cfg.alpha_lr)] if alpha_p else []
            self.optimizers = [_adam([g for g, _ in groups], [lr for _, lr in groups], cfg.optimizer_impl)]
        elif cfg.update_mode == "sequential":
            self.optimizers = [
                _adam([critic_p], [cfg.critic_lr], cfg.optimizer_impl),
                _adam([actor_p], [cfg.actor_lr], cfg.optimizer_impl),
            ]
            self.optimizers += [_adam([alpha_p], [cfg.alpha_lr], cfg.optimizer_impl)] if alpha_p else []
        else:
            raise ValueError(f"unknown update_mode {cfg.update_mode!r}")
        self._online = critic_p
        self._target = list(self.critic_target.parameters())
        self.target_low = -float("inf") if reward_low is None else reward_low / (1.0 - cfg.gamma)
        if return_low is not None:
            self.target_low = float(return_low)
        self.updates = 0
        self._bf16 = cfg.use_bf16  # the hardware probe once, not per update
        if cfg.update_threads == 2:
            self._split = _SplitUpdate(self)

    # ---- inputs -----------------------------------------------------------------------------------
    def _autocast(self):
        if self._bf16:
            return torch.autocast("cpu", dtype=torch.bfloat16)
        return contextlib.nullcontext()

    def update_normalizers(self, obs: np.ndarray, goals: np.ndarray) -> None:
        self.obs_norm.update(np.clip(self.encoding(obs), -self.cfg.clip_obs, self.cfg.clip_obs))
        self.goal_norm.update(np.clip(goals, -self.cfg.clip_obs, self.cfg.clip_obs))

    def unit_action(self, action: np.ndarray) -> torch.Tensor:
        """Actions in env units (as replay stores them) -> the networks' [-1, 1], float32."""
        unit = (np.asarray(action, np.float64) - self.action_bias) / self.action_scale
        return torch.from_numpy(unit.astype(np.float32))

    @torch.inference_mode()
    def q_value(self, obs: np.ndarray, goal: np.ndarray, action: np.ndarray) -> np.ndarray:
        """(N,) the critic's estimate (min over the ensemble) for actions (N, act_dim) in env units:
        what the learner believes an action is worth, to tell a critic that cannot rank actions
        from an actor that does not follow it."""
        x = self.inputs(obs, goal)
        return self.critic(x, self.unit_action(action)).min(0).values.double().numpy()

    # ---- update -----------------------------------------------------------------------------------
    def _tensors(self, batch: Batch, demo: Batch | None):
        parts = [batch] if demo is None else [batch, demo]

        def cat(name: str) -> torch.Tensor:
            return torch.from_numpy(np.concatenate([getattr(p, name) for p in parts]))

        act = self.unit_action(np.concatenate([p.action for p in parts]))
        ones = [np.ones(p.reward.shape[0], np.float32) if p.discount is None else p.discount for p in parts]
        discount = self.cfg.gamma * torch.from_numpy(np.concatenate(ones).astype(np.float32))
        return cat("obs"), cat("goal"), act, cat("reward"), cat("next_obs"), discount

    @torch.no_grad()
    def _next_action(
        self, nx: torch.Tensor, generator: torch.Generator | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """(a' ~ pi(s'), log pi(a' | s')) for the TD target."""
        na, nlogp, _ = self.actor(nx, generator)
        return na, nlogp

    def _target_q(
        self,
        nx: torch.Tensor,
        reward: torch.Tensor,
        discount: torch.Tensor,
        alpha: torch.Tensor,
        next_action: tuple[torch.Tensor, torch.Tensor] | None = None,
    ) -> torch.Tensor:
        """TD targets; ``next_action`` when it was drawn elsewhere (the split update's helper thread)."""
        with torch.no_grad():
            na, nlogp = self._next_action(nx) if next_action is None else next_action
            tq = self.critic_target(nx, na).min(0).values.float() - alpha * nlogp.float()
            y = reward + discount * tq
            return y.clamp(self.target_low, 0.0) if self.cfg.clip_target else y

    def _critic_loss(self, x, act, y) -> tuple[torch.Tensor, torch.Tensor]:
        q = self.critic(x, act).float()
        return _td_loss(q, y), q

    def _actor_loss(self, x, act, q_demo, alpha, n_demo: int, critic=None, generator=None):
        """``q_demo``: the critics' Q of the demonstrated actions on the last ``n_demo`` rows (the
        Q-filter's reference); ``critic``: whose (detached) Q the actor climbs, the agent's own by default."""
        pa, logp, mean_a = self.actor(x, generator)
        qpi = (self.critic if critic is None else critic)(x, pa, detach=True).min(0).values.float()
        logp = logp.float()
        actor_loss = (alpha * logp - qpi).mean()
        bc_loss = torch.zeros(())
        bc_fraction = torch.zeros(())
        if n_demo:
            d = slice(x.shape[0] - n_demo, None)
            keep = torch.ones(n_demo)
            if self.cfg.q_filter:
                keep = (q_demo.detach().min(0).values > qpi.detach()[d]).float()
            per = (mean_a[d].float() - act[d]).pow(2).sum(-1)
            bc_loss = (per * keep).sum() / n_demo
            bc_fraction = keep.mean()
            actor_loss = actor_loss + self.cfg.bc_weight * bc_loss
        return actor_loss, logp, bc_loss, bc_fraction

    def _alpha_loss(self, logp: torch.Tensor) -> torch.Tensor:
        return -(self.log_alpha * (logp.detach() + self.target_entropy)).mean()

    def _losses(self, obs, goal, act, reward, next_obs, discount, n_demo: int):
        """All losses of one fused update; returns (total loss, metrics)."""
        alpha = self.log_alpha.detach().exp()
        x, nx = self.inputs(obs, goal), self.inputs(next_obs, goal)
        with self._autocast():
            y = self._target_q(nx, reward, discount, alpha)
            critic_loss, q = self._critic_loss(x, act, y)
            q_demo = q[:, q.shape[1] - n_demo :]
            actor_loss, logp, bc_loss, bc_fraction = self._actor_loss(x, act, q_demo, alpha, n_demo)
            total = critic_loss + actor_loss
            if self.cfg.learn_alpha:
                total = total + self._alpha_loss(logp)
        metrics = _metrics(critic_loss, actor_loss, alpha, q, logp, bc_loss, bc_fraction)
        return total, metrics

    def update(self, batch: Batch, demo: Batch | None = None) -> torch.Tensor:
        """One gradient step; returns the metrics named in ``METRICS`` as one tensor (no host sync)."""
        if self._split is not None:
            return self._split.chunk([self._tensors(batch, demo)], _n_demo(demo))
        obs, goal, act, reward, next_obs, discount = self._tensors(batch, demo)
        n_demo = _n_demo(demo)
        if self.cfg.update_mode == "fused":
            total, metrics = self._losses(obs, goal, act, reward, next_obs, discount, n_demo)
            opt = self.optimizers[0]
            opt.zero_grad(set_to_none=True)
            total.backward()
            opt.step()
        else:
            metrics = self._sequential_update(obs, goal, act, reward, next_obs, discount, n_demo)
        self.soft_update()
        self.updates += 1
        return metrics

    def update_chunk(self, batches: list[tuple[Batch, Batch | None]]) -> torch.Tensor:
        """One gradient step per (batch, demo) pair, in order; returns their metrics summed. With
        ``update_threads: 2`` the pairs are one chunk: the two halves exchange weights only at its
        start (``thread_sync_every`` pairs at most make a chunk; the trainer's algorithms cut them)."""
        if self._split is None or not batches:
            return sum((self.update(b, d) for b, d in batches), torch.zeros(len(METRICS)))
        demos = {_n_demo(d) for _, d in batches}
        if len(demos) != 1:
            raise ValueError(f"one chunk takes demonstration batches of one size, got {sorted(demos)}")
        return self._split.chunk([self._tensors(b, d) for b, d in batches], demos.pop())

    def _sequential_update(self, obs, goal, act, reward, next_obs, discount, n_demo: int) -> torch.Tensor:
        alpha = self.log_alpha.detach().exp()
        x, nx = self.inputs(obs, goal), self.inputs(next_obs, goal)
        with self._autocast():
            y = self._target_q(nx, reward, discount, alpha)
            critic_loss, q = self._critic_loss(x, act, y)
        self.optimizers[0].zero_grad(set_to_none=True)
        critic_loss.backward()
        self.optimizers[0].step()
        with self._autocast():
            q_demo = q[:, q.shape[1] - n_demo :]
            actor_loss, logp, bc_loss, bc_fraction = self._actor_loss(x, act, q_demo, alpha, n_demo)
        self.optimizers[1].zero_grad(set_to_none=True)
        actor_loss.backward()
        self.optimizers[1].step()
        if self.cfg.learn_alpha:
            self.optimizers[2].zero_grad(set_to_none=True)
            self._alpha_loss(logp).backward()
            self.optimizers[2].step()
        return _metrics(critic_loss, actor_loss, alpha, q, logp, bc_loss, bc_fraction)

    @torch.no_grad()
    def soft_update(self) -> None:
        """target <- polyak * target + (1 - polyak) * online, as one fused foreach op."""
        torch._foreach_lerp_(self._target, self._online, 1.0 - self.cfg.polyak)

    # ---- state ------------------------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "critic_target": self.critic_target.state_dict(),
            "log_alpha": self.log_alpha.detach().clone(),
            "optimizers": [o.state_dict() for o in self.optimizers],
            "obs_norm": self.obs_norm.state_dict(),
            "goal_norm": self.goal_norm.state_dict(),
            "updates": self.updates,
            **({"split_generator": self._split.generator.get_state()} if self._split is not None else {}),
        }

    def load_state_dict(self, state: dict) -> None:
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.critic_target.load_state_dict(state["critic_target"])
        with torch.no_grad():
            self.log_alpha.copy_(state["log_alpha"])
        for opt, s in zip(self.optimizers, state["optimizers"], strict=True):
            opt.load_state_dict(s)
        self.obs_norm.load_state_dict(state["obs_norm"])
        self.goal_norm.load_state_dict(state["goal_norm"])
        self.updates = int(state["updates"])
        if self._split is not None:
            self._split.generator.set_state(state["split_generator"])


class _SplitUpdate:
    """The fused update on two threads (``update_threads: 2``), a chunk of updates at a time: the
    two halves exchange weights only when a chunk starts, so a loaded machine (where every hand-over
    between threads may lose the core to another process) pays it once per chunk, not per update.

    At a chunk's start the critics are copied for the helper thread (nothing runs then). The helper
    draws the next actions a' ~ pi(s') of every update in the chunk with the actor as it is then,
    handing each over as soon as it is drawn, then takes the chunk's actor halves (actor + BC +
    temperature losses, their Adam steps) against that copy of the critics. This thread takes the
    critic halves (TD target from those next actions and the temperature at the chunk's start,
    critic loss, Adam step, polyak targets). So within a chunk of k updates each half trains against
    the other's networks from the chunk's start, up to k - 1 updates behind the fused update's
    one-step lag; a chunk of one is the fused update's arithmetic. The helper draws its noise in
    that order (next actions, then the actor's) from a generator of its own."""

    def __init__(self, agent: SACAgent) -> None:
        self.agent = agent
        self.critic_view = copy.deepcopy(agent.critic).requires_grad_(False)
        self._pair = (list(self.critic_view.parameters()), list(agent.critic.parameters()))
        # seeded from torch's global stream, so that torch.manual_seed still fixes the run
        self.generator = torch.Generator().manual_seed(int(torch.randint(0, 2**62, ()).item()))
        self._pool: ThreadPoolExecutor | None = None

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_pool": None}  # a deep copy gets its own helper thread when it updates

    def chunk(self, tensors: list[tuple], n_demo: int) -> torch.Tensor:
        """``len(tensors)`` updates, one per batch (``SACAgent._tensors``); their metrics summed."""
        ag = self.agent
        if self._pool is None:
            self._pool = ThreadPoolExecutor(1, thread_name_prefix="sac-actor-half")
        with torch.no_grad():
            torch._foreach_copy_(*self._pair)
        alpha = ag.log_alpha.detach().exp()
        inputs = [(ag.inputs(t[0], t[1]), ag.inputs(t[4], t[1])) for t in tensors]  # (s, g), (s', g)
        next_actions: list[Future] = [Future() for _ in tensors]
        acts = [t[2] for t in tensors]
        actor_halves = self._pool.submit(self._actor_halves, inputs, acts, n_demo, next_actions)
        critic = []
        try:
            for (x, nx), (_, _, act, reward, _, discount), na in zip(
                inputs, tensors, next_actions, strict=True
            ):
                with ag._autocast():
                    q = ag.critic(x, act).float()
                    critic_loss = _td_loss(q, ag._target_q(nx, reward, discount, alpha, na.result()))
                opt = ag.optimizers[0]
                opt.zero_grad(set_to_none=True)
                critic_loss.backward()
                opt.step()
                ag.soft_update()
                ag.updates += 1
                critic.append((critic_loss, q))
        finally:
            actor = actor_halves.result()
        total = torch.zeros(len(METRICS))
        for (critic_loss, q), (actor_loss, a, logp, bc_loss, bc_fraction) in zip(critic, actor, strict=True):
            total += _metrics(critic_loss, actor_loss, a, q, logp, bc_loss, bc_fraction)
        return total

    def _actor_halves(self, inputs, acts, n_demo: int, next_actions: list[Future]) -> list[tuple]:
        ag = self.agent
        try:
            with ag._autocast():
                for (_, nx), na in zip(inputs, next_actions, strict=True):
                    na.set_result(ag._next_action(nx, self.generator))
        except BaseException as exc:  # the critic half waits on these: hand it the error instead
            for na in next_actions:
                if not na.done():
                    na.set_exception(exc)
            raise
        out, opt = [], ag.optimizers[1]
        for (x, _), act in zip(inputs, acts, strict=True):
            alpha = ag.log_alpha.detach().exp()
            with ag._autocast():
                q_demo = None
                if n_demo:
                    d = slice(x.shape[0] - n_demo, None)
                    with torch.no_grad():
                        q_demo = self.critic_view(x[d], act[d]).float()
                actor_loss, logp, bc_loss, bc_fraction = ag._actor_loss(
                    x, act, q_demo, alpha, n_demo, self.critic_view, self.generator
                )
                total = actor_loss + ag._alpha_loss(logp) if ag.cfg.learn_alpha else actor_loss
            opt.zero_grad(set_to_none=True)
            total.backward()
            opt.step()
            out.append((actor_loss, alpha, logp, bc_loss, bc_fraction))
        return out


def update_flops(obs_dim: int, goal_dim: int, act_dim: int, hidden: int, layers: int, batch: int) -> float:
    """Analytic FLOPs (2 per multiply-add) of one fused update's matmuls, forward and backward.

    Forward: actor on s and s', twin critics on (s, a), on (s, pi(s)) and the twin targets on
    (s', pi(s')). Backward: weight and input gradients (2x forward) for the actor on s and the
    critics on (s, a), except the first layer's input gradient, which nothing needs; input
    gradients only (1x forward) through the detached critics on (s, pi(s)).
    """
    in_dim = obs_dim + goal_dim

    def macs(d_in: int, d_out: int) -> tuple[int, int]:
        dims = [d_in] + [hidden] * layers + [d_out]
        total = sum(a * b for a, b in itertools.pairwise(dims))
        return total, total - dims[0] * dims[1]  # all layers, layers after the first

    actor, actor_tail = macs(in_dim, 2 * act_dim)
    critic, critic_tail = macs(in_dim + act_dim, 1)
    critic, critic_tail = 2 * critic, 2 * critic_tail
    forward = 2 * actor + 3 * critic
    backward = (actor + actor_tail) + (critic + critic_tail) + critic
    return 2.0 * batch * (forward + backward)
