"""SAC pieces: fused twin critics, tanh-Gaussian log-probs, polyak targets, loss routing, FLOP count."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch
from torch import distributions

from lgr2_ros.rl.core.config import make_config
from lgr2_ros.rl.core.networks import EnsembleCritic, TanhGaussianActor
from lgr2_ros.rl.core.replay import Batch
from lgr2_ros.rl.core.sac import METRICS, SACAgent, update_flops

OBS, G, A, B = 6, 3, 2, 32
# One intra-op thread, as the trainer uses: two threads stall when the other core is busy.
torch.set_num_threads(1)


def small_cfg(**kw):
    return make_config("cpu", {"hidden": 16, "layers": 2, "batch_size": B, **kw})


def batch(seed: int = 0, n: int = B) -> Batch:
    rng = np.random.default_rng(seed)
    f = np.float32
    return Batch(
        rng.normal(size=(n, OBS)).astype(f),
        rng.normal(size=(n, G)).astype(f),
        rng.uniform(-1, 1, (n, A)).astype(f),
        -rng.integers(0, 2, n).astype(f),
        rng.normal(size=(n, OBS)).astype(f),
        np.zeros(n, int),
        np.zeros(n, int),
        np.zeros(n, int),
    )


def test_ensemble_members_are_independent_mlps() -> None:
    torch.manual_seed(0)
    critic = EnsembleCritic(5, 8, 2, n=2)
    obs, act = torch.randn(4, 3), torch.randn(4, 2)
    q = critic(obs, act)
    assert q.shape == (2, 4)
    x = torch.cat([obs, act], -1)
    for i in range(2):
        h = x
        for layer in critic.layers[:-1]:
            h = torch.relu(h @ layer.weight[i] + layer.bias[i])
        last = critic.layers[-1]
        torch.testing.assert_close(q[i], (h @ last.weight[i] + last.bias[i]).squeeze(-1))


def test_tanh_gaussian_log_prob_matches_torch_distributions() -> None:
    torch.manual_seed(1)
    actor = TanhGaussianActor(4, 3, 16, 2)
    obs = torch.randn(64, 4)
    torch.manual_seed(2)
    action, log_prob, _ = actor(obs)
    mean, log_std = actor._features(obs)
    dist = distributions.TransformedDistribution(
        distributions.Independent(distributions.Normal(mean, log_std.exp()), 1),
        [distributions.TanhTransform(cache_size=1)],
    )
    torch.manual_seed(2)
    pre = mean + log_std.exp() * torch.randn_like(mean)
    torch.testing.assert_close(action, torch.tanh(pre))
    torch.testing.assert_close(log_prob, dist.log_prob(torch.tanh(pre)), atol=2e-3, rtol=1e-4)


def test_acting_samples_the_action_the_loss_would_sample() -> None:
    """``sample`` (acting) and ``forward`` (losses) draw the same noise: same seed, same action."""
    torch.manual_seed(1)
    actor = TanhGaussianActor(4, 3, 16, 2)
    obs = torch.randn(8, 4)
    torch.manual_seed(5)
    action = actor(obs)[0]
    torch.manual_seed(5)
    assert torch.equal(actor.sample(obs), action)
    assert not torch.equal(actor.sample(obs), action)  # the next draw differs


def test_polyak_update_is_the_convex_combination() -> None:
    agent = SACAgent(OBS, G, A, small_cfg(polyak=0.9))
    with torch.no_grad():
        for p in agent.critic.parameters():
            p.add_(1.0)
    before = [p.clone() for p in agent.critic_target.parameters()]
    agent.soft_update()
    for old, new, online in zip(
        before, agent.critic_target.parameters(), agent.critic.parameters(), strict=True
    ):
        torch.testing.assert_close(new, 0.9 * old + 0.1 * online)


def test_td_target_uses_the_per_sample_discount_and_the_reward_floor() -> None:
    torch.manual_seed(0)
    cfg = small_cfg(bf16=False)
    agent = SACAgent(OBS, G, A, cfg, reward_low=-3.0)
    b = batch()
    n = b.reward.shape[0]
    b.discount = np.where(np.arange(n) % 2 == 0, 0.0, 1.0).astype(np.float32)
    _, goal, _, reward, next_obs, discount = agent._tensors(b, batch(1))  # demo part: no discount
    assert torch.equal(discount[:n], cfg.gamma * torch.from_numpy(b.discount))
    assert torch.all(discount[n:] == torch.tensor(cfg.gamma, dtype=torch.float32))
    nx = agent.inputs(next_obs, goal)
    y = agent._target_q(nx, reward, discount, torch.tensor(0.1))
    assert torch.equal(y[:n:2], reward[:n:2].clamp(-3.0 / (1 - cfg.gamma), 0.0))  # no bootstrap
    assert agent.target_low == -3.0 / (1 - cfg.gamma)
    assert SACAgent(OBS, G, A, cfg, reward_low=None).target_low == -float("inf")
    bounded = SACAgent(OBS, G, A, cfg, reward_low=-3.0, return_low=-0.5)  # a finite horizon's floor
    yb = bounded._target_q(nx, reward, discount, torch.tensor(0.1))
    assert bounded.target_low == -0.5 and yb.min() == -0.5 and yb.max() <= 0.0


def test_actor_loss_sends_no_gradient_to_the_critic() -> None:
    torch.manual_seed(0)
    agent = SACAgent(OBS, G, A, small_cfg(bf16=False))
    b = batch()
    obs, goal, act, _, _, _ = agent._tensors(b, None)
    x = agent.inputs(obs, goal)
    q = agent.critic(x, act)
    loss, *_ = agent._actor_loss(x, act, q, torch.tensor(0.1), 0)
    loss.backward()
    assert all(p.grad is None for p in agent.critic.parameters())
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in agent.actor.parameters())


@pytest.mark.parametrize(("mode", "threads"), [("fused", 1), ("sequential", 1), ("fused", 2)])
@pytest.mark.parametrize("bf16", [False, True])
def test_updates_fit_a_fixed_batch(mode: str, threads: int, bf16: bool) -> None:
    torch.manual_seed(0)
    # gamma 0: the TD target is the reward, so the critic loss must fall towards 0
    cfg = small_cfg(update_mode=mode, update_threads=threads, bf16=bf16, gamma=0.0)
    agent = SACAgent(OBS, G, A, cfg)
    b = batch()
    first = agent.update(b)
    for _ in range(150):
        last = agent.update(b)
    assert first.shape == (len(METRICS),) and torch.isfinite(last).all()
    assert last[0] < 0.2 * first[0]  # critic loss
    assert agent.updates == 151


def test_split_update_is_the_fused_update() -> None:
    """update_threads 2 runs the critic and actor halves on two threads, each against the other's
    networks from before the step: given the fused update's noise, the same numbers."""
    torch.manual_seed(0)
    fused = SACAgent(OBS, G, A, small_cfg(bf16=False))
    split = SACAgent(OBS, G, A, small_cfg(bf16=False, update_threads=2))
    for name in ("actor", "critic", "critic_target"):
        getattr(split, name).load_state_dict(getattr(fused, name).state_dict())
    for step in range(4):  # demonstration rows too: the BC term and its Q-filter
        split._split.generator.set_state(torch.get_rng_state())
        m_fused = fused.update(batch(step), batch(100 + step, n=8))
        m_split = split.update(batch(step), batch(100 + step, n=8))
        assert torch.equal(m_fused, m_split)
    for a, b in zip(fused.state_dict()["actor"].values(), split.state_dict()["actor"].values(), strict=True):
        assert torch.equal(a, b)
    for name in ("critic", "critic_target"):
        for a, b in zip(getattr(fused, name).parameters(), getattr(split, name).parameters(), strict=True):
            assert torch.equal(a, b)
    assert torch.equal(fused.log_alpha, split.log_alpha) and split.updates == 4


def test_a_split_chunk_trains_each_half_against_the_other_from_its_start() -> None:
    """update_chunk: the halves exchange weights only when a chunk starts, so within it the actor
    climbs the critics as they were then (and the targets use the actor as it was then)."""
    torch.manual_seed(0)
    chunked = SACAgent(OBS, G, A, small_cfg(update_threads=2))
    stepped = copy.deepcopy(chunked)
    pairs = [(batch(i), batch(50 + i, n=8)) for i in range(3)]
    before = [p.detach().clone() for p in chunked.critic.parameters()]
    metrics = chunked.update_chunk(pairs)
    assert metrics.shape == (len(METRICS),) and chunked.updates == 3
    view = list(chunked._split.critic_view.parameters())
    assert all(torch.equal(a, b) for a, b in zip(before, view, strict=True))
    assert not all(torch.equal(a, b) for a, b in zip(before, chunked.critic.parameters(), strict=True))
    for b, d in pairs:  # chunks of one, from the same state and noise: the same data, other numbers
        stepped.update(b, d)
    assert not torch.equal(chunked.actor.head.weight, stepped.actor.head.weight)
    with pytest.raises(ValueError, match="demonstration batches of one size"):
        chunked.update_chunk([(batch(0), batch(1, n=8)), (batch(0), None)])


def test_split_update_state_round_trips_and_copies() -> None:
    """Its noise generator is part of the state (exact resume); a deep copy (the hierarchy's drift
    reference) gets a helper thread of its own and updates alike."""
    torch.manual_seed(0)
    a = SACAgent(OBS, G, A, small_cfg(update_threads=2))
    a.update_normalizers(batch(0).obs, batch(0).goal)
    a.update(batch(0))
    b = SACAgent(OBS, G, A, small_cfg(update_threads=2))
    b.load_state_dict(a.state_dict())
    c = copy.deepcopy(a)
    m = [x.update(batch(1)) for x in (a, b, c)]
    assert torch.equal(m[0], m[1]) and torch.equal(m[0], m[2])
    assert len(a.optimizers) == 2  # the critics' Adam and the actor's + temperature's


def test_retired_compile_key_loads_saved_configs_and_refuses_requests() -> None:
    assert small_cfg(compile=False) == small_cfg()  # a run folder's config.yaml from before
    with pytest.raises(ValueError, match=r"'compile' was removed: torch\.compile of the update was slower"):
        small_cfg(compile=True)


def test_q_value_ranks_actions_in_env_units() -> None:
    # a one-step bandit in an action box of [0, 4]: reward 0 where the first coordinate is above 2,
    # -1 elsewhere; gamma 0, so Q is the reward. Read as unit actions, a = 1 would lie in the
    # rewarded half: only the env-to-unit mapping ranks a = 3 above it
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    agent = SACAgent(OBS, G, A, small_cfg(gamma=0.0), np.zeros(A), np.full(A, 4.0))
    n = 256
    act = rng.uniform(0.0, 4.0, (n, A)).astype(np.float32)
    reward = -(act[:, 0] <= 2.0).astype(np.float32)
    obs, goal = np.zeros((n, OBS), np.float32), np.zeros((n, G), np.float32)
    b = Batch(obs, goal, act, reward, obs, np.zeros(n, int), np.zeros(n, int), np.zeros(n, int))
    for _ in range(300):
        agent.update(b)
    q = agent.q_value(obs[:2], goal[:2], np.array([[3.0, 3.0], [1.0, 1.0]]))
    assert q.shape == (2,)
    assert q[0] > -0.25 and q[1] < -0.75


def test_bc_term_with_q_filter_is_reported() -> None:
    torch.manual_seed(0)
    agent = SACAgent(OBS, G, A, small_cfg(bc_weight=1.0))
    m = agent.update(batch(0), batch(1, n=8))
    bc_loss, bc_fraction = m[METRICS.index("bc_loss")], m[METRICS.index("bc_fraction")]
    assert bc_loss >= 0 and 0 <= bc_fraction <= 1


def test_update_flops_counts_matmuls() -> None:
    # one hidden layer, batch 1, counted by hand
    hidden, layers, batch_size = 4, 1, 1
    in_dim, act = OBS + G, A
    actor = in_dim * hidden + hidden * 2 * act
    critic = 2 * ((in_dim + act) * hidden + hidden * 1)
    actor_tail, critic_tail = hidden * 2 * act, 2 * hidden
    fwd = 2 * actor + 3 * critic
    bwd = (actor + actor_tail) + (critic + critic_tail) + critic
    assert update_flops(OBS, G, A, hidden, layers, batch_size) == 2 * (fwd + bwd)
    # the shipped configuration: ~1.1 GFLOP per update
    assert 1.0e9 < update_flops(20, 3, 4, 256, 3, 256) < 1.3e9
