"""An asymmetric actor-critic for stable-baselines3 PPO, with a condition-blind start.

The observation is ``[common | force | privileged]`` (`training.residual.ObsLayout`).

- The actor reads ``common`` and ``force``. Its first layer is split in two: a
  layer over ``common`` and a bias-free layer over ``force`` whose weights start
  at zero, so at initialisation the force features do not reach the action.
- The critic reads ``common`` and ``privileged`` (the simulator's CoM and
  capture-point errors, push, payload, friction): the same inputs in every
  feedback condition.
- Every other weight is drawn from a generator of its own seeded with
  ``init_seed``, in a fixed order, from shapes that do not depend on the number of
  force features; the action head starts at zero (the mean residual is 0, so the
  deterministic initial policy is exactly the base controller).

Hence, for one ``init_seed``, the policies of the ``none``, ``sensed`` and
``estimated`` conditions are identical functions at the start (tested): the
conditions differ only in what training does with the force inputs.
"""

from __future__ import annotations

import torch
from stable_baselines3.common.policies import ActorCriticPolicy
from torch import nn


def _mlp(sizes: list[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for a, b in zip(sizes[:-1], sizes[1:], strict=True):
        layers += [nn.Linear(a, b), nn.Tanh()]
    return nn.Sequential(*layers)


class AsymmetricExtractor(nn.Module):
    """SB3's ``mlp_extractor`` slot: actor and critic latents from disjoint input blocks.

    Args:
        n_common, n_force, n_privileged: block sizes of the observation.
        net_arch: hidden sizes, the same for actor and critic (tanh activations).
    """

    def __init__(self, n_common: int, n_force: int, n_privileged: int, net_arch: list[int]):
        super().__init__()
        if not net_arch:
            raise ValueError("net_arch needs at least one hidden layer")
        self.n_common, self.n_force, self.n_privileged = n_common, n_force, n_privileged
        h = list(net_arch)
        self.actor_in = nn.Linear(n_common, h[0])
        self.actor_force = nn.Linear(n_force, h[0], bias=False) if n_force else None
        self.actor_rest = _mlp(h)
        self.critic = _mlp([n_common + n_privileged, *h])
        self.latent_dim_pi = self.latent_dim_vf = h[-1]

    def _blocks(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        c, f = self.n_common, self.n_force
        return x[..., :c], x[..., c : c + f], x[..., c + f :]

    def forward_actor(self, features: torch.Tensor) -> torch.Tensor:
        """Actor latent from the common and force blocks."""
        common, force, _ = self._blocks(features)
        z = self.actor_in(common)
        if self.actor_force is not None:
            z = z + self.actor_force(force)
        return self.actor_rest(torch.tanh(z))

    def forward_critic(self, features: torch.Tensor) -> torch.Tensor:
        """Critic latent from the common and privileged blocks."""
        common, _, priv = self._blocks(features)
        return self.critic(torch.cat([common, priv], dim=-1))

    def forward(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.forward_actor(features), self.forward_critic(features)

    def common_linears(self) -> list[nn.Linear]:
        """The linear layers whose shapes do not depend on ``n_force``, in init order."""
        rest = [m for m in self.actor_rest if isinstance(m, nn.Linear)]
        critic = [m for m in self.critic if isinstance(m, nn.Linear)]
        return [self.actor_in, *rest, *critic]


class AsymmetricPolicy(ActorCriticPolicy):
    """`ActorCriticPolicy` with an `AsymmetricExtractor` and the init of the module doc.

    Extra keyword arguments: ``n_common``, ``n_force``, ``n_privileged`` (the
    layout), ``init_seed`` (the weights' generator seed). ``net_arch`` is a list of
    hidden sizes shared by actor and critic.
    """

    def __init__(
        self, *args, n_common: int, n_force: int, n_privileged: int, init_seed: int = 0, **kwargs
    ) -> None:
        self._layout = (int(n_common), int(n_force), int(n_privileged))
        self.init_seed = int(init_seed)
        kwargs["ortho_init"] = False  # replaced by `_init_weights`
        super().__init__(*args, **kwargs)

    def _build_mlp_extractor(self) -> None:
        n = sum(self._layout)
        if self.features_dim != n:
            raise ValueError(f"observation has {self.features_dim} values, layout says {n}")
        arch = self.net_arch if isinstance(self.net_arch, list) else self.net_arch["pi"]
        self.mlp_extractor = AsymmetricExtractor(*self._layout, list(arch))

    def _build(self, lr_schedule) -> None:
        super()._build(lr_schedule)
        self._init_weights()

    @torch.no_grad()
    def _init_weights(self) -> None:
        """Orthogonal init (SB3's gains) from a generator of ``init_seed``; force
        weights and the action head at zero."""
        g = torch.Generator().manual_seed(self.init_seed)
        ex = self.mlp_extractor
        for layer in ex.common_linears():
            nn.init.orthogonal_(layer.weight, gain=2**0.5, generator=g)
            layer.bias.zero_()
        nn.init.orthogonal_(self.value_net.weight, gain=1.0, generator=g)
        self.value_net.bias.zero_()
        if ex.actor_force is not None:
            ex.actor_force.weight.zero_()
        self.action_net.weight.zero_()
        self.action_net.bias.zero_()

    def actor_parameters(self) -> list[nn.Parameter]:
        """The parameters of the action distribution only (the critic shares none)."""
        ex = self.mlp_extractor
        mods = [ex.actor_in, ex.actor_rest, self.action_net]
        if ex.actor_force is not None:
            mods.append(ex.actor_force)
        return [p for m in mods for p in m.parameters()] + [self.log_std]

    def _get_constructor_parameters(self) -> dict:
        data = super()._get_constructor_parameters()
        n_common, n_force, n_priv = self._layout
        data.update(
            n_common=n_common, n_force=n_force, n_privileged=n_priv, init_seed=self.init_seed
        )
        return data
