"""Actor and critic networks for SAC.

The twin critics are one *ensemble* module: their weights are stacked as (n, in, out)
and every layer is a single ``torch.baddbmm``, so both critics cost one kernel per
layer instead of two and their backward pass is fused the same way. The actor is a
plain MLP with a tanh-squashed Gaussian head.
"""

from __future__ import annotations

import itertools
import math

import torch
from torch import nn
from torch.nn import functional as nnf

LOG_STD_MIN = -5.0
LOG_STD_MAX = 2.0

ACTIVATIONS = {"relu": nnf.relu, "tanh": torch.tanh, "elu": nnf.elu}


def _activation(name: str):
    if name not in ACTIVATIONS:
        raise ValueError(f"unknown activation {name!r}; choose from {sorted(ACTIVATIONS)}")
    return ACTIVATIONS[name]


class EnsembleLinear(nn.Module):
    """``n`` independent linear layers evaluated in one batched matmul: (n, B, in) -> (n, B, out)."""

    def __init__(self, n: int, in_features: int, out_features: int) -> None:
        super().__init__()
        self.weight = nn.Parameter(torch.empty(n, in_features, out_features))
        self.bias = nn.Parameter(torch.empty(n, 1, out_features))
        # Same init as nn.Linear (kaiming-uniform with a=sqrt(5)), per member.
        bound = 1.0 / math.sqrt(in_features)
        nn.init.uniform_(self.weight, -bound, bound)
        nn.init.uniform_(self.bias, -bound, bound)

    def forward(self, x: torch.Tensor, detach: bool = False) -> torch.Tensor:
        w, b = (self.weight.detach(), self.bias.detach()) if detach else (self.weight, self.bias)
        return torch.baddbmm(b, x, w)


class EnsembleCritic(nn.Module):
    """``n`` Q-networks Q_i(s, a) evaluated together; returns (n, B).

    ``detach=True`` evaluates with detached weights, so a loss through it (the actor's)
    sends gradients only to the actions, never to the critic. That lets the actor, critic
    and temperature losses share one backward pass and one optimizer step.
    """

    def __init__(self, in_dim: int, hidden: int, layers: int, n: int = 2, activation: str = "relu") -> None:
        super().__init__()
        self.n = n
        dims = [in_dim] + [hidden] * layers + [1]
        self.layers = nn.ModuleList(EnsembleLinear(n, a, b) for a, b in itertools.pairwise(dims))
        self.act = _activation(activation)

    def forward(self, obs: torch.Tensor, action: torch.Tensor, detach: bool = False) -> torch.Tensor:
        x = torch.cat([obs, action], dim=-1).unsqueeze(0).expand(self.n, -1, -1)
        for layer in self.layers[:-1]:
            x = self.act(layer(x, detach))
        return self.layers[-1](x, detach).squeeze(-1)


class TanhGaussianActor(nn.Module):
    """pi(a | s): an MLP giving mean and log-std; actions are tanh(N(mean, std)) in [-1, 1]."""

    def __init__(self, in_dim: int, act_dim: int, hidden: int, layers: int, activation: str = "relu") -> None:
        super().__init__()
        dims = [in_dim] + [hidden] * layers
        self.trunk = nn.ModuleList(nn.Linear(a, b) for a, b in itertools.pairwise(dims))
        self.head = nn.Linear(hidden, 2 * act_dim)
        self.act = _activation(activation)

    def _features(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x = obs
        for layer in self.trunk:
            x = self.act(layer(x))
        mean, log_std = self.head(x).chunk(2, dim=-1)
        return mean, log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)

    def _draw(
        self, obs: torch.Tensor, generator: torch.Generator | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """(mean, log_std, noise, pre-tanh sample): the one noise draw acting and the losses share.
        ``generator`` (default: torch's global one) lets a thread draw without touching the others'."""
        mean, log_std = self._features(obs)
        if generator is None:
            noise = torch.randn_like(mean)
        else:
            noise = torch.randn(mean.shape, generator=generator, dtype=mean.dtype)
        return mean, log_std, noise, mean + log_std.exp() * noise

    def forward(
        self, obs: torch.Tensor, generator: torch.Generator | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Sample with the reparameterisation trick: (action, log_prob, deterministic action)."""
        mean, log_std, noise, pre = self._draw(obs, generator)
        action = torch.tanh(pre)
        # log N(pre; mean, std) minus the tanh Jacobian, in the numerically stable form
        # log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u)).
        log_prob = (-0.5 * noise.pow(2) - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)
        log_prob = log_prob - (2.0 * (math.log(2.0) - pre - nnf.softplus(-2.0 * pre))).sum(-1)
        return action, log_prob, torch.tanh(mean)

    def sample(self, obs: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """The action ``forward`` would sample, without the log-prob it needs for the losses:
        acting takes this every tick, and the log-prob was a third of it."""
        return torch.tanh(self._draw(obs, generator)[3])

    def deterministic(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self._features(obs)[0])
