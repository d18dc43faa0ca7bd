"""A hindsight oracle on the residual task: could *any* residual have saved (b)'s falls?

The privileged probes (`training.probes`) ask whether a simple rule that knows
the state beats controller (b). The oracle asks a wider question with more
knowledge: for one episode on which (b) falls, is there a residual *sequence*
(the residual policies' action, added to (b)'s and clipped, from the push's
onset on) with which the robot does not fall? It searches with the simulator
itself: the whole env (MuJoCo state, wrappers, the attitude filter, every named
random stream) is pickled at the push's onset and every candidate sequence is
rolled out from that snapshot, so the oracle knows the push and the sensor noise
to come. A rescue it finds shows what hindsight reaches through the task's action
within its class of sequences (a search that finds none does not prove there is
none); how *fragile* its rescues are (re-rolled with small noise added) and whether
they have a direction (`ablations`: negated, reversed) say whether a policy that
must react could learn them.

Candidate sequences (`ResidualSequence`): piecewise constant in ``segments`` windows of
``segment_s`` seconds from the push's onset, zero afterwards; shape
(segments, 4) in the task's action units, (segments, 5) in a
`training.timing.StepTimingTask` env (the fifth component the gait clock's rate, whose
base value is 0), or (segments, 6) in a `training.hip.TrunkTiltTask` env (the trunk's
commanded pitch and roll, base value 0). The search is the cross-entropy method
(`cem_rescue`): Gaussian candidates around a mean, refitted to the ones that fell
latest, stopped at the first candidate that does not fall. That first survivor is one
random draw among the many sequences that save the walk, so as a *label* (a teacher
for a policy, `training.distil`) it is not a function of the state. `smallest_rescue`
shrinks a survivor toward zero instead: the smallest scale of it on a grid that still
saves the walk, then a few cross-entropy rounds whose elites are the survivors of least
norm. Its label is the least-norm rescue it finds: the same walk gives the same label
for a given random stream, and labels near (b)'s own behaviour are small.

The base controller must be stateless between calls (as (b) is: `training.controllers
.ImuAnkleStabiliser`): a rollout calls it on the snapshot's observations without
restoring any controller state.
"""

from __future__ import annotations

import pickle
from collections.abc import Callable
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

Controller = Callable[[np.ndarray], np.ndarray]


_TASK = ("step-x", "step-y", "ankle-pitch", "ankle-roll")
COMPONENTS = {
    4: _TASK,
    5: (*_TASK, "clock-rate"),
    6: (*_TASK, "trunk-pitch", "trunk-roll"),
}
"""Each searched action's components by its size: `training.actions.FootstepAnkleTask`'s,
with `training.timing.StepTimingTask`'s clock rate, or with `training.hip.TrunkTiltTask`'s
trunk tilt."""


@dataclass(frozen=True)
class ResidualSequence:
    """How candidate residuals are shaped: ``segments`` windows of ``segment_s`` from the push."""

    segments: int = 10
    segment_s: float = 0.2
    dims: int = 4

    def __post_init__(self) -> None:
        if self.dims not in COMPONENTS:
            raise ValueError(
                f"dims must be 4 (the task's action), 5 (with timing) or 6 (with the trunk's "
                f"tilt), got {self.dims}"
            )
        if self.segments < 1:
            raise ValueError(f"segments must be >= 1, got {self.segments}")
        if not self.segment_s > 0:
            raise ValueError(f"segment_s must be positive, got {self.segment_s}")

    @property
    def names(self) -> tuple[str, ...]:
        """The action's components, in order (`COMPONENTS`)."""
        return COMPONENTS[self.dims]

    @property
    def shape(self) -> tuple[int, int]:
        """(segments, dims): one action per window."""
        return (self.segments, self.dims)

    @property
    def horizon_s(self) -> float:
        """How long after the push's onset the windows last [s]."""
        return self.segments * self.segment_s

    def validate(self, residual: np.ndarray) -> np.ndarray:
        """``residual`` as a float64 array of `shape`; ValueError if its shape is wrong or
        it holds NaN/inf."""
        r = np.asarray(residual, dtype=np.float64)
        if r.shape != self.shape:
            raise ValueError(f"residual must have shape {self.shape}, got {r.shape}")
        if not np.isfinite(r).all():
            raise ValueError(f"residual must be finite, got {np.count_nonzero(~np.isfinite(r))} "
                             "NaN/inf entries")  # fmt: skip
        return r

    def window(self, time_s: float, push_start_s: float) -> int | None:
        """The window a control step at env time ``time_s`` [s] falls in (None: before the
        push's onset or after the last window)."""
        w = int(np.floor((time_s - push_start_s) / self.segment_s + 1e-9))
        return w if 0 <= w < self.segments else None


@dataclass(frozen=True)
class Snapshot:
    """An episode frozen at its push's onset: the pickled env and its last observation."""

    blob: bytes
    push_start_s: float
    seed: int


def padded_action(controller: Controller, obs: np.ndarray, dims: int) -> np.ndarray:
    """The controller's action, zero-padded to ``dims`` (a 4-dim controller leaves the
    clock rate of a `training.timing.StepTimingTask` at 0)."""
    a = np.zeros(dims)
    base = np.asarray(controller(obs), dtype=np.float64).ravel()
    if base.size > dims:
        raise ValueError(f"the controller returned {base.size} components, the env takes {dims}")
    a[: base.size] = base
    return a


class PaddedController:
    """A controller whose actions are zero-padded to ``dims`` (`padded_action`); ``reset``
    passes on."""

    def __init__(self, controller: Controller, dims: int) -> None:
        self.base, self.dims = controller, int(dims)
        self.params = getattr(controller, "params", {})

    def reset(self) -> None:
        """Reset the wrapped controller."""
        self.base.reset()

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return padded_action(self.base, obs, self.dims).astype(np.float32)


def snapshot_at_push(env: gym.Env, controller: Controller, seed: int) -> Snapshot | None:
    """Run ``controller`` from ``reset(seed)`` to the first step at or after the push's onset.

    Returns None if the episode has no push or ends before it.
    """
    obs, info = env.reset(seed=seed)
    if not info["pushes"]:
        return None
    push = float(info["pushes"][0][0])
    inner = env.unwrapped
    dims = env.action_space.shape[0]
    while inner.time_s + 1e-9 < push:
        obs, _, terminated, truncated, _ = env.step(padded_action(controller, obs, dims))
        if terminated or truncated:
            return None
    return Snapshot(pickle.dumps((env, obs)), push, seed)


def rollout(
    snap: Snapshot,
    controller: Controller,
    residual: np.ndarray,
    seq: ResidualSequence,
    trace: list | None = None,
) -> tuple[bool, float]:
    """(fell, end time [s]) of the snapshot's episode with ``residual`` (seq.shape) on top.

    The task receives clip(controller(obs) + residual[window], -1, 1) while a window
    lasts and controller(obs) afterwards, to the episode's end. ``trace``, if given,
    gets one (env time before the step [s], action sent (dims,), MuJoCo qpos after the
    step) tuple per control step.
    """
    r = seq.validate(residual)
    env, obs = pickle.loads(snap.blob)
    inner = env.unwrapped
    try:
        while True:
            a = padded_action(controller, obs, seq.dims)
            w = seq.window(inner.time_s, snap.push_start_s)
            if w is not None:
                a = np.clip(a + r[w], -1.0, 1.0)
            t_s = float(inner.time_s)
            obs, _, terminated, truncated, info = env.step(a.astype(np.float32))
            if trace is not None:
                trace.append((t_s, a.copy(), inner.data.qpos.copy()))
            if terminated or truncated:
                fell = bool(info.get("fell")) or bool(info.get("diverged"))
                return fell, float(inner.time_s)
    finally:
        env.close()


def cem_rescue(
    snap: Snapshot,
    controller: Controller,
    seq: ResidualSequence,
    rng: np.random.Generator,
    *,
    population: int = 24,
    elites: int = 6,
    iterations: int = 8,
    std0: float = 0.5,
    std_floor: float = 0.05,
) -> dict:
    """Cross-entropy search for a residual sequence that avoids the fall (module doc).

    Returns ``rescued``, ``rollouts`` (how many were run), ``residual`` (the first
    survivor, or the latest-falling candidate), ``fall_time_s`` (None if rescued).
    """
    if not 0 < elites <= population:
        raise ValueError(f"need 0 < elites <= population, got {elites}, {population}")
    if iterations < 1 or not std0 > 0 or std_floor < 0:
        raise ValueError(
            f"need iterations >= 1, std0 > 0 and std_floor >= 0, got {iterations}, {std0}, "
            f"{std_floor}"
        )
    mean = np.zeros(seq.shape)
    std = np.full(seq.shape, std0)
    best_t, best_r, n = -np.inf, np.zeros(seq.shape), 0
    for _ in range(iterations):
        cand = np.clip(mean + std * rng.standard_normal((population, *seq.shape)), -1.0, 1.0)
        times = np.empty(population)
        for i, r in enumerate(cand):
            fell, t = rollout(snap, controller, r, seq)
            n += 1
            if not fell:
                return {"rescued": True, "rollouts": n, "residual": r.tolist(), "fall_time_s": None}
            times[i] = t
            if t > best_t:
                best_t, best_r = t, r
        top = cand[np.argsort(times)[-elites:]]
        mean, std = top.mean(axis=0), top.std(axis=0) + std_floor
    return {"rescued": False, "rollouts": n, "residual": best_r.tolist(), "fall_time_s": best_t}


def survival_under_noise(
    snap: Snapshot,
    controller: Controller,
    seq: ResidualSequence,
    centre: np.ndarray,
    std: float,
    draws: int,
    rng: np.random.Generator,
) -> int:
    """How many of ``draws`` rollouts with clip(centre + N(0, std^2), -1, 1) do not fall."""
    if not std >= 0 or draws < 0:
        raise ValueError(f"need std >= 0 and draws >= 0, got {std}, {draws}")
    c = np.asarray(centre, dtype=np.float64).reshape(seq.shape)
    alive = 0
    for _ in range(draws):
        r = np.clip(c + std * rng.standard_normal(seq.shape), -1.0, 1.0)
        alive += not rollout(snap, controller, r, seq)[0]
    return alive


def ablations(
    snap: Snapshot, controller: Controller, seq: ResidualSequence, residual: np.ndarray
) -> dict[str, bool]:
    """Which parts of a rescuing residual still rescue: does the walk survive with

    - ``only-<dim>``: that action component kept, the others zeroed;
    - ``drop-<dim>``: that component zeroed;
    - ``only-windows-<a>-<b>``: windows a..b-1 kept (a third of the sequence), the rest
      zeroed;
    - ``negated``: -residual (the same perturbation, every direction reversed);
    - ``reversed``: its windows in reverse order (the same values, another timing).

    A recovery with a direction fails when negated; one with a timing when reversed.
    A walk that any perturbation saves survives both as often as the rescue itself. The
    part-wise ablations alone cannot tell redundant levers from randomness.
    """
    r = np.asarray(residual, dtype=np.float64).reshape(seq.shape)
    out = {}
    for i, name in enumerate(seq.names):
        keep = np.zeros(seq.dims)
        keep[i] = 1.0
        out[f"only-{name}"] = not rollout(snap, controller, r * keep, seq)[0]
        out[f"drop-{name}"] = not rollout(snap, controller, r * (1.0 - keep), seq)[0]
    edges = np.unique(np.linspace(0, seq.segments, 4).round().astype(int))
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        w = np.zeros(seq.shape)
        w[a:b] = 1.0
        out[f"only-windows-{a}-{b}"] = not rollout(snap, controller, r * w, seq)[0]
    out["negated"] = not rollout(snap, controller, -r, seq)[0]
    out["reversed"] = not rollout(snap, controller, r[::-1].copy(), seq)[0]
    return out


def rms(residual: np.ndarray) -> float:
    """Root mean square of a residual sequence per component [task units] (0 for zeros)."""
    r = np.asarray(residual, dtype=np.float64)
    return float(np.sqrt((r**2).mean())) if r.size else 0.0


ALPHAS = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
"""`smallest_rescue`'s default grid of scales, tried from the smallest up."""


def smallest_rescue(
    snap: Snapshot,
    controller: Controller,
    seq: ResidualSequence,
    rng: np.random.Generator,
    found_residual: np.ndarray,
    *,
    alphas: tuple[float, ...] = ALPHAS,
    population: int = 16,
    elites: int = 4,
    iterations: int = 6,
    std_rel: float = 0.3,
    std_floor: float = 0.01,
) -> dict:
    """The least-norm rescue found by shrinking a known survivor ``found_residual``.

    1. Scale: alpha * found_residual for alpha in ``alphas`` (ascending, each in [0, 1];
       1 is added if missing), rolled out from the smallest up; the first that survives
       is the best so far. Alpha 0 is the base controller alone: a walk it saves gets a
       zero residual and the search stops there. If only alpha 1 is left,
       ``found_residual`` itself is rolled out, and one that falls is refused
       (ValueError): the shrinking starts from a survivor.
    2. ``iterations`` cross-entropy rounds of ``population`` candidates
       clip(mean + std N(0, 1), -1, 1) from mean = the best survivor, std = ``std_rel``
       times its rms (at least ``std_floor``). Candidates are ranked survivors first, by
       rms ascending, then fallers by fall time, latest first (a candidate that falls
       ranks below every survivor); the ``elites`` best refit mean and std (+
       ``std_floor``). From the second round on, the first candidate is the mean itself
       (the average of small survivors is smaller than each). Every survivor of less rms
       than the best replaces it.

    All randomness is ``rng``'s: the same snapshot, survivor and stream give the same
    result. Norms are the rms per component (`rms`), task units.

    Returns ``residual`` (seq.shape as lists, the least-norm survivor found), ``rms`` (its
    rms), ``rms_found`` (``found_residual``'s), ``alpha`` (the grid's smallest surviving
    scale), ``rollouts`` (all rollouts run), ``rollouts_alpha`` (those of step 1) and
    ``rms_rounds`` (the best rms after each round).
    """
    r0 = seq.validate(found_residual)
    grid = sorted({float(a) for a in alphas} | {1.0})
    if not all(0.0 <= a <= 1.0 for a in grid):
        raise ValueError(f"alphas must lie in [0, 1], got {list(alphas)}")
    if not 0 < elites <= population or iterations < 0:
        raise ValueError(f"need 0 < elites <= population and iterations >= 0, got {elites}, "
                         f"{population}, {iterations}")  # fmt: skip
    if not (std_rel > 0 and std_floor >= 0):
        raise ValueError(f"need std_rel > 0 and std_floor >= 0, got {std_rel}, {std_floor}")
    n = 0
    best, alpha = None, None
    for a in grid:
        cand = a * r0
        n += 1
        if not rollout(snap, controller, cand, seq)[0]:
            best, alpha = cand, a
            break
    if best is None:
        raise ValueError(f"found_residual does not save the walk of seed {snap.seed}: "
                         "shrinking starts from a survivor")  # fmt: skip
    out = {"rms_found": rms(r0), "alpha": alpha, "rollouts_alpha": n, "rms_rounds": []}
    best_rms = rms(best)
    if best_rms > 0.0:
        mean = best.copy()
        std = np.full(seq.shape, max(std_rel * best_rms, std_floor))
        for k in range(iterations):
            cand = np.clip(mean + std * rng.standard_normal((population, *seq.shape)), -1, 1)
            if k > 0:
                cand[0] = mean
            keys = np.empty(population)
            for i, c in enumerate(cand):
                fell, t = rollout(snap, controller, c, seq)
                n += 1
                if fell:  # below every survivor (an rms is >= 0), later falls higher
                    keys[i] = 1.0 + 1.0 / (1.0 + t)
                else:
                    keys[i] = -1.0 / (1.0 + rms(c))  # in (-1, 0]: less rms, lower key
                    if rms(c) < best_rms:
                        best, best_rms = c.copy(), rms(c)
            top = cand[np.argsort(keys, kind="stable")[:elites]]
            mean, std = top.mean(axis=0), top.std(axis=0) + std_floor
            out["rms_rounds"].append(best_rms)
    return {"residual": best.tolist(), "rms": best_rms, "rollouts": n, **out}
