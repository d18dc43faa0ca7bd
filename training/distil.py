"""Distilling the hindsight oracle into a policy by behaviour cloning.

The oracle (`training.oracle`) finds, with hindsight, residual sequences that save
some of controller (b)'s falls. Whether a policy can hold that knowledge from what
the robot senses is a supervised question first: record the rescues as
(actor observation, residual) pairs, fit a network to them, act with it.

- `record_pairs`: from an oracle `Snapshot` and a residual sequence, roll the
  episode on and record, at every control step inside the sequence's windows,
  the observation the actor would see and the residual the sequence adds there.
  A walk (b) survives is recorded with a zero sequence: the pairs that teach the
  network to leave (b) alone.
- `fit_mlp`: a tanh MLP fitted by weighted mean squared error (torch, one thread,
  deterministic for a seed); `FittedNet` holds it with its input normaliser and
  saves and loads both.
- `DistilledResidual`: (b) plus ``scale * clip(net(obs), -1, 1)``, clipped to the
  task's range, as a controller of the task env. With ``gate="push"`` it acts only
  within ``window_s`` after the env's *true* push onset, read from the simulator's
  push schedule: a privileged gate, an upper-bound probe of what the cloned map
  holds when it is told when to act. It is not an arm: a robot is not told.

This is plain behaviour cloning (no DAgger): the network learns on the states the
oracle's rescues and (b)'s survivals visit, and meets others once it acts.
"""

from __future__ import annotations

import pickle
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from training.oracle import Controller, ResidualSequence, Snapshot, padded_action

GATES = ("none", "push")
"""When a `DistilledResidual` acts: every step, or only after the true push onset."""


def record_pairs(
    snap: Snapshot,
    controller: Controller,
    residual: np.ndarray,
    seq: ResidualSequence,
    columns: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The (observation, residual) pairs of a snapshot's episode rolled on with ``residual``.

    The episode runs as `training.oracle.rollout` runs it (the task receives
    clip(controller(obs) + residual[window], -1, 1)), from the push's onset until the
    last window closes or the episode ends.

    Args:
        snap: the episode frozen at its push's onset (`training.oracle.snapshot_at_push`).
        controller: the base controller (stateless, as for `rollout`).
        residual: (segments, dims) task units, the sequence (zeros: the base controller).
        seq: the sequence's shape.
        columns: (n,) indices of the task observation the actor reads
            (`training.residual.task_index`'s common block, then its force block).

    Returns:
        obs: (T, n) float32, the actor's observation before each control step (the task
            observation's ``columns``; units as the task's observation).
        res: (T, dims) float64, the residual added at that step, task action units.
    """
    r = seq.validate(residual)
    cols = np.asarray(columns, dtype=np.int64)
    env, obs = pickle.loads(snap.blob)
    inner = env.unwrapped
    xs: list[np.ndarray] = []
    ys: list[np.ndarray] = []
    try:
        while (w := seq.window(inner.time_s, snap.push_start_s)) is not None:
            xs.append(np.asarray(obs, dtype=np.float32)[cols].copy())
            ys.append(r[w].copy())
            a = np.clip(padded_action(controller, obs, seq.dims) + r[w], -1.0, 1.0)
            obs, _, terminated, truncated, _ = env.step(a.astype(np.float32))
            if terminated or truncated:
                break
    finally:
        env.close()
    n = cols.size
    if not xs:
        return np.zeros((0, n), np.float32), np.zeros((0, seq.dims))
    return np.stack(xs), np.stack(ys)


def _mlp(n_in: int, hidden: Sequence[int], n_out: int) -> torch.nn.Sequential:
    layers: list[torch.nn.Module] = []
    last = n_in
    for h in hidden:
        layers += [torch.nn.Linear(last, int(h)), torch.nn.Tanh()]
        last = int(h)
    layers.append(torch.nn.Linear(last, n_out))
    return torch.nn.Sequential(*layers)


@dataclass
class FittedNet:
    """A residual network with its input normaliser.

    Attributes:
        net: the MLP, normalised observation (B, n) -> residual (B, out), task units
            before clipping.
        mean, std: (n,) float64, the training observations' per-column mean and standard
            deviation (columns with std < 1e-6 get 1: left unscaled).
        hidden: the hidden layer widths.
        columns: (n,) the task observation's column indices the net reads.
    """

    net: torch.nn.Sequential
    mean: np.ndarray
    std: np.ndarray
    hidden: tuple[int, ...]
    columns: np.ndarray

    @property
    def n_in(self) -> int:
        return int(self.mean.size)

    @property
    def n_out(self) -> int:
        return int(self.net[-1].out_features)

    @classmethod
    def zeros(cls, columns: np.ndarray, n_out: int = 4, hidden: Sequence[int] = (8,)) -> FittedNet:
        """A net whose every weight and bias is 0: it predicts a zero residual everywhere."""
        cols = np.asarray(columns, dtype=np.int64)
        net = _mlp(cols.size, hidden, n_out)
        with torch.no_grad():
            for p in net.parameters():
                p.zero_()
        return cls(net, np.zeros(cols.size), np.ones(cols.size), tuple(hidden), cols)

    def predict(self, obs: np.ndarray) -> np.ndarray:
        """(B, out) float64 residuals of (B, n) observations (or (out,) of one (n,))."""
        x = np.asarray(obs, dtype=np.float64)
        if x.shape[-1] != self.n_in:
            raise ValueError(f"the net reads {self.n_in} observation columns, got {x.shape}")
        z = torch.as_tensor((x - self.mean) / self.std, dtype=torch.float32)
        with torch.no_grad():
            return self.net(z).numpy().astype(np.float64)

    def save(self, path: Path) -> None:
        """Write the net, its normaliser and its columns to ``path`` (torch format)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        torch.save(
            {
                "state_dict": self.net.state_dict(),
                "mean": torch.as_tensor(self.mean, dtype=torch.float64),
                "std": torch.as_tensor(self.std, dtype=torch.float64),
                "hidden": list(self.hidden),
                "columns": torch.as_tensor(self.columns, dtype=torch.int64),
                "n_out": self.n_out,
            },
            path,
        )

    @classmethod
    def load(cls, path: Path) -> FittedNet:
        """A net written by `save`; ValueError naming the file if it is not one."""
        try:
            d = torch.load(Path(path), weights_only=True)
            hidden = tuple(int(h) for h in d["hidden"])
            cols = d["columns"].numpy().astype(np.int64)
            net = _mlp(cols.size, hidden, int(d["n_out"]))
            net.load_state_dict(d["state_dict"])
        except (KeyError, TypeError, RuntimeError, pickle.UnpicklingError) as exc:
            raise ValueError(f"{path} is not a distilled net ({exc!r})") from None
        return cls(net, d["mean"].numpy(), d["std"].numpy(), hidden, cols)


def normaliser(obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(mean, std), each (n,), of (N, n) observations; std < 1e-6 becomes 1."""
    x = np.asarray(obs, dtype=np.float64)
    sd = x.std(axis=0)
    return x.mean(axis=0), np.where(sd < 1e-6, 1.0, sd)


def fit_mlp(
    obs: np.ndarray,
    res: np.ndarray,
    weight: np.ndarray,
    columns: np.ndarray,
    *,
    hidden: Sequence[int] = (128, 128),
    iterations: int = 3000,
    batch: int = 512,
    lr: float = 1e-3,
    seed: int = 0,
    losses: list[float] | None = None,
) -> FittedNet:
    """Fit ``net(normalised obs) ~ res`` by weighted MSE with Adam on random minibatches.

    Args:
        obs: (N, n) actor observations (`record_pairs`).
        res: (N, out) target residuals, task units.
        weight: (N,) >= 0, each sample's weight in the loss.
        columns: (n,) the task observation's columns ``obs`` holds (kept with the net).
        hidden, iterations, batch, lr: the MLP's widths and the optimiser's settings.
        seed: seeds the initial weights and the minibatches (one torch thread: the
            same data and seed give the same net bit for bit).
        losses: if given, gets each iteration's minibatch loss.
    """
    x = np.asarray(obs, dtype=np.float64)
    y = np.asarray(res, dtype=np.float64)
    w = np.asarray(weight, dtype=np.float64)
    if x.ndim != 2 or y.ndim != 2 or len(x) != len(y) or w.shape != (len(x),):
        raise ValueError(
            f"need obs (N, n), res (N, out) and weight (N,), got {x.shape}, {y.shape}, {w.shape}"
        )
    if len(x) == 0:
        raise ValueError("no samples to fit")
    if not (np.isfinite(x).all() and np.isfinite(y).all() and np.isfinite(w).all()):
        raise ValueError("obs, res and weight must be finite")
    if (w < 0).any() or not w.sum() > 0:
        raise ValueError("weights must be >= 0 and not all 0")
    if iterations < 1 or batch < 1 or not lr > 0 or any(int(h) < 1 for h in hidden):
        raise ValueError(f"need iterations, batch, widths >= 1 and lr > 0, got "
                         f"{iterations}, {batch}, {list(hidden)}, {lr}")  # fmt: skip
    torch.set_num_threads(1)
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    mean, std = normaliser(x)
    net = _mlp(x.shape[1], hidden, y.shape[1])
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    xt = torch.as_tensor((x - mean) / std, dtype=torch.float32)
    yt = torch.as_tensor(y, dtype=torch.float32)
    wt = torch.as_tensor(w, dtype=torch.float32)
    for _ in range(iterations):
        i = torch.as_tensor(rng.integers(0, len(x), batch))
        loss = (wt[i, None] * (net(xt[i]) - yt[i]) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        if losses is not None:
            losses.append(loss.item())
    cols = np.asarray(columns, dtype=np.int64)
    if cols.shape != (x.shape[1],):
        raise ValueError(f"columns must be ({x.shape[1]},), got {cols.shape}")
    return FittedNet(net, mean, std, tuple(int(h) for h in hidden), cols)


class DistilledResidual:
    """(b) plus a fitted residual: ``clip(base(obs) + scale clip(net(obs), -1, 1), -1, 1)``.

    Args:
        env: the task env it acts in (for the env time and, with ``gate="push"``, the
            true push schedule).
        base: the base controller (controller (b)), task observation -> (4,) action.
        fitted: the net (`fit_mlp`, `FittedNet.load`); it reads ``fitted.columns`` of
            the task observation.
        scale: the residual's weight, >= 0 (0: the base controller exactly).
        gate: ``"none"``: act at every step; ``"push"``: only at steps whose env time t
            has 0 <= t - onset < ``window_s`` for a push onset of the episode (read from
            the simulator: privileged, see the module docstring), the base controller
            elsewhere.
        window_s: the push gate's length [s] (the oracle's windows span 2 s).
    """

    def __init__(
        self,
        env: gym.Env,
        base: Controller,
        fitted: FittedNet,
        scale: float = 1.0,
        gate: str = "none",
        window_s: float = 2.0,
    ) -> None:
        if gate not in GATES:
            raise ValueError(f"gate must be one of {GATES}, got {gate!r}")
        if not (np.isfinite(scale) and scale >= 0):
            raise ValueError(f"scale must be finite and >= 0, got {scale}")
        if not window_s > 0:
            raise ValueError(f"window_s must be positive, got {window_s}")
        n = env.observation_space.shape[0]
        if fitted.columns.size and (fitted.columns.min() < 0 or fitted.columns.max() >= n):
            raise ValueError(f"the net reads columns up to {fitted.columns.max()}, the env's "
                             f"observation has {n}")  # fmt: skip
        if fitted.n_out != 4:
            raise ValueError(f"the net must output the task's 4 components, gives {fitted.n_out}")
        self.env, self.base, self.fitted = env, base, fitted
        self.scale, self.gate, self.window_s = float(scale), gate, float(window_s)
        self.params = {"base": dict(getattr(base, "params", {})), "scale": self.scale,
                       "gate": gate, "window_s": self.window_s}  # fmt: skip
        torch.set_num_threads(1)
        self.reset()

    def reset(self) -> None:
        """The net has no memory; the base controller and the episode's tallies are reset.

        Tallies: ``last_residual`` (4,) task units, what the last call added;
        ``acting_steps``, the calls since the reset at which the residual acted;
        ``residual_sq`` (4,), the sum of the squared residuals added [task units^2].
        """
        self.base.reset()
        self.last_residual = np.zeros(4)
        self.acting_steps = 0
        self.residual_sq = np.zeros(4)

    def acting(self) -> bool:
        """Whether the residual acts at the env's current time (the gate)."""
        if self.gate == "none":
            return True
        inner = self.env.unwrapped
        t = inner.time_s
        return any(0.0 <= t - p.start_s + 1e-9 < self.window_s for p in inner.push_schedule.pushes)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """(4,) float32 task action of a task observation."""
        a = np.asarray(self.base(obs), dtype=np.float64)
        if self.scale == 0.0 or not self.acting():
            self.last_residual = np.zeros(4)
            return a.astype(np.float32)
        x = np.asarray(obs, dtype=np.float32)[self.fitted.columns]
        r = self.scale * np.clip(self.fitted.predict(x), -1.0, 1.0).ravel()
        self.last_residual = r
        self.acting_steps += 1
        self.residual_sq += r**2
        return np.clip(a + r, -1.0, 1.0).astype(np.float32)
