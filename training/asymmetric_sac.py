"""An asymmetric actor-critic for stable-baselines3 SAC, with a condition-blind start.

The off-policy twin of `training.asymmetric` (PPO), over the same observation
``[common | force | privileged]`` (`training.residual.ObsLayout`):

- The actor reads ``common`` and ``force``; the columns of its first layer that
  read ``force`` start at zero, so at initialisation the force features do not
  reach the action.
- The twin critics Q(s, a) read ``common``, ``privileged`` and the action: the
  same inputs in every feedback condition.
- Every other weight is drawn from a generator of its own seeded with
  ``init_seed``, in a fixed order, from shapes that do not depend on the number of
  force features. The mean head starts at zero (the deterministic action
  tanh(0) = 0 is the base controller exactly) and the log-std head at a constant
  ``log_std_init`` (exploration as measured safe for the PPO designs).

`ResidualSAC` is SB3's SAC with two changes for a residual on a controller that
already walks: exploration always samples the policy (SB3 samples the action
space uniformly before ``learning_starts``: uniform residuals of up to 0.10 m of
footstep knock the walker over), and an actor warm-up: for every update at or
before ``actor_warmup_steps`` env steps the actor's and the entropy
coefficient's learning rates are 0, so the critics learn the base controller's
values before any gradient moves the policy (a function of the step count, so a
resumed run freezes the same updates); after it the actor may learn more slowly
than the critics (``actor_learning_rate``).
"""

from __future__ import annotations

import torch
from gymnasium import spaces
from stable_baselines3 import SAC
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.sac.policies import SACPolicy
from torch import nn


class ActorBlocks(BaseFeaturesExtractor):
    """The actor's inputs: the first ``n_common + n_force`` observation values."""

    def __init__(self, observation_space: spaces.Box, n_common: int, n_force: int) -> None:
        super().__init__(observation_space, n_common + n_force)
        self.n = n_common + n_force

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return obs[..., : self.n]


class CriticBlocks(BaseFeaturesExtractor):
    """The critic's inputs: ``common`` and ``privileged`` (the force block dropped)."""

    def __init__(
        self, observation_space: spaces.Box, n_common: int, n_force: int, n_privileged: int
    ) -> None:
        super().__init__(observation_space, n_common + n_privileged)
        self.n_common, self.n_actor = n_common, n_common + n_force

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.cat([obs[..., : self.n_common], obs[..., self.n_actor :]], dim=-1)


def _linears(module: nn.Module) -> list[nn.Linear]:
    return [m for m in module.modules() if isinstance(m, nn.Linear)]


class AsymmetricSACPolicy(SACPolicy):
    """`SACPolicy` with block-selecting extractors and the init of the module doc.

    Extra keyword arguments: ``n_common``, ``n_force``, ``n_privileged`` (the
    layout), ``init_seed`` (the weights' generator seed). ``net_arch`` is a list of
    hidden sizes shared by the actor and the critics; ``log_std_init`` is the
    log-std head's initial bias (SB3 uses it only with gSDE).
    """

    def __init__(
        self, *args, n_common: int, n_force: int, n_privileged: int, init_seed: int = 0, **kwargs
    ) -> None:
        self._layout = (int(n_common), int(n_force), int(n_privileged))
        self.init_seed = int(init_seed)
        kwargs["share_features_extractor"] = False
        super().__init__(*args, **kwargs)

    def make_actor(self, features_extractor: BaseFeaturesExtractor | None = None):
        n = sum(self._layout)
        if self.observation_space.shape != (n,):
            raise ValueError(f"observation has shape {self.observation_space.shape}, layout {n}")
        blocks = ActorBlocks(self.observation_space, *self._layout[:2])
        return super().make_actor(blocks)

    def make_critic(self, features_extractor: BaseFeaturesExtractor | None = None):
        return super().make_critic(CriticBlocks(self.observation_space, *self._layout))

    def _build(self, lr_schedule) -> None:
        super()._build(lr_schedule)
        self._init_weights()
        self.critic_target.load_state_dict(self.critic.state_dict())

    @torch.no_grad()
    def _init_weights(self) -> None:
        """Orthogonal init (gain sqrt 2; 1 on the Q outputs) from a generator of
        ``init_seed``; the force columns and the mean head at zero, the log-std head
        at ``log_std_init``."""
        g = torch.Generator().manual_seed(self.init_seed)
        n_common = self._layout[0]
        first, *rest = _linears(self.actor.latent_pi)
        w = torch.empty(first.out_features, n_common)
        nn.init.orthogonal_(w, gain=2**0.5, generator=g)
        first.weight.zero_()
        first.weight[:, :n_common] = w
        first.bias.zero_()
        for layer in rest:
            nn.init.orthogonal_(layer.weight, gain=2**0.5, generator=g)
            layer.bias.zero_()
        for q in self.critic.q_networks:
            layers = _linears(q)
            for i, layer in enumerate(layers):
                gain = 1.0 if i == len(layers) - 1 else 2**0.5
                nn.init.orthogonal_(layer.weight, gain=gain, generator=g)
                layer.bias.zero_()
        self.actor.mu.weight.zero_()
        self.actor.mu.bias.zero_()
        self.actor.log_std.weight.zero_()
        self.actor.log_std.bias.fill_(self.actor_kwargs["log_std_init"])

    def _get_constructor_parameters(self) -> dict:
        data = super()._get_constructor_parameters()
        n_common, n_force, n_priv = self._layout
        data.update(
            n_common=n_common, n_force=n_force, n_privileged=n_priv, init_seed=self.init_seed
        )
        return data


class ResidualSAC(SAC):
    """SAC that explores with its policy from the first step and can warm its
    critics up before the actor moves (module doc).

    Args:
        actor_warmup_steps: the actor and the entropy coefficient stay put for every
            update at or before this many env steps (0: no warm-up).
        actor_learning_rate: the actor's learning rate after the warm-up (None: the
            critics' ``learning_rate``).
        residual_anchor: the actor loss's weight on its mean squared residual (`train`).
        fixed_exploration: the log-std head never learns (exploration stays at its
            initial std); needs a fixed ``ent_coef``.
        *args, **kwargs: `stable_baselines3.SAC`'s.
    """

    def __init__(
        self,
        *args,
        actor_warmup_steps: int = 0,
        actor_learning_rate: float | None = None,
        residual_anchor: float = 0.0,
        fixed_exploration: bool = False,
        **kwargs,
    ) -> None:
        if actor_warmup_steps < 0:
            raise ValueError(f"actor_warmup_steps must be >= 0, got {actor_warmup_steps}")
        if actor_learning_rate is not None and not actor_learning_rate > 0:
            raise ValueError(f"actor_learning_rate must be > 0, got {actor_learning_rate}")
        if not residual_anchor >= 0:
            raise ValueError(f"residual_anchor must be >= 0, got {residual_anchor}")
        self.actor_warmup_steps = int(actor_warmup_steps)
        self.actor_learning_rate = actor_learning_rate
        self.residual_anchor = float(residual_anchor)
        self.fixed_exploration = bool(fixed_exploration)
        if self.fixed_exploration and str(kwargs.get("ent_coef", "auto")).startswith("auto"):
            raise ValueError("fixed_exploration needs a fixed ent_coef (e.g. 0.0), not 'auto'")
        super().__init__(*args, **kwargs)

    def _setup_model(self) -> None:
        super()._setup_model()
        if self.fixed_exploration:  # the log-std head keeps its initial constant
            for p in self.actor.log_std.parameters():
                p.requires_grad_(False)

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        """SB3's SAC update; with ``residual_anchor`` > 0 the actor's loss also pays
        ``residual_anchor`` x mean(a^2) for its residual a (in Q units per squared
        action unit): the base controller's action is where the critics' data are, and
        the anchor keeps the actor from following their extrapolated slopes away
        from it (the idea of TD3+BC, with the base controller as the behaviour)."""
        if self.residual_anchor == 0.0:
            super().train(gradient_steps, batch_size)
            return
        anchored_update(self, gradient_steps, batch_size)

    def _sample_action(self, learning_starts: int, action_noise=None, n_envs: int = 1):
        # the policy's own noise from step 0: never the action space's uniform draw
        return super()._sample_action(0, action_noise, n_envs)

    def _update_learning_rate(self, optimizers) -> None:
        super()._update_learning_rate(optimizers)
        if self.num_timesteps <= self.actor_warmup_steps:
            frozen = [self.actor.optimizer, self.ent_coef_optimizer]
            for opt in (o for o in frozen if o is not None):
                for group in opt.param_groups:
                    group["lr"] = 0.0
        elif self.actor_learning_rate is not None:
            for group in self.actor.optimizer.param_groups:
                group["lr"] = self.actor_learning_rate


def anchored_update(model: ResidualSAC, gradient_steps: int, batch_size: int) -> None:
    """``gradient_steps`` SAC updates of ``model`` (temperature, twin critics, actor,
    target critics, in SAC's order), the actor's loss with the residual anchor."""
    import numpy as np
    import torch.nn.functional as F
    from stable_baselines3.common.utils import polyak_update

    model.policy.set_training_mode(True)
    optimizers = [model.actor.optimizer, model.critic.optimizer]
    if model.ent_coef_optimizer is not None:
        optimizers.append(model.ent_coef_optimizer)
    model._update_learning_rate(optimizers)
    actor_losses, anchors = [], []
    for step in range(gradient_steps):
        batch = model.replay_buffer.sample(batch_size, env=model._vec_normalize_env)
        discount = batch.discounts if batch.discounts is not None else model.gamma
        act_pi, log_pi = model.actor.action_log_prob(batch.observations)
        log_pi = log_pi.reshape(-1, 1)
        if model.ent_coef_optimizer is not None:
            alpha = torch.exp(model.log_ent_coef.detach())
            alpha_loss = -(model.log_ent_coef * (log_pi + model.target_entropy).detach()).mean()
            model.ent_coef_optimizer.zero_grad()
            alpha_loss.backward()
            model.ent_coef_optimizer.step()
        else:
            alpha = model.ent_coef_tensor
        with torch.no_grad():  # the soft Bellman target from the target critics
            act_next, log_next = model.actor.action_log_prob(batch.next_observations)
            q_next = torch.cat(model.critic_target(batch.next_observations, act_next), dim=1)
            soft_next = q_next.min(dim=1, keepdim=True)[0] - alpha * log_next.reshape(-1, 1)
            target = batch.rewards + (1 - batch.dones) * discount * soft_next
        q_now = model.critic(batch.observations, batch.actions)
        critic_loss = 0.5 * sum(F.mse_loss(q, target) for q in q_now)
        model.critic.optimizer.zero_grad()
        critic_loss.backward()
        model.critic.optimizer.step()
        q_pi = torch.cat(model.critic(batch.observations, act_pi), dim=1).min(dim=1, keepdim=True)[
            0
        ]
        anchor = (act_pi**2).mean()
        actor_loss = (alpha * log_pi - q_pi).mean() + model.residual_anchor * anchor
        model.actor.optimizer.zero_grad()
        actor_loss.backward()
        model.actor.optimizer.step()
        actor_losses.append(actor_loss.item())
        anchors.append(anchor.item())
        if step % model.target_update_interval == 0:
            polyak_update(model.critic.parameters(), model.critic_target.parameters(), model.tau)
            polyak_update(model.batch_norm_stats, model.batch_norm_stats_target, 1.0)
    model._n_updates += gradient_steps
    model.logger.record("train/n_updates", model._n_updates, exclude="tensorboard")
    model.logger.record("train/actor_loss", np.mean(actor_losses))
    model.logger.record("train/residual_sq", np.mean(anchors))
