"""Run the scripted walk and write its pictures and figures.

    python -m suralp_env.tools.walk --out out/walk [--no-video] [--seed 0]

Writes, in ``--out``:
- ``feet_trajectories.png``: feet x and z with DS/LS/RS bands (the paper's Fig. 3);
- ``true_corner_forces.png``: true corner normal forces of each foot (Figs. 4-5 layout);
- ``walk.gif``: the walk seen by the tracking camera (headless, MUJOCO_GL=egl);
- ``walk_summary.json``: the walk's measured figures (distance, slip, contact agreement).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from suralp_env.cli import parser
from suralp_env.plotting import (
    corner_force_ylim,
    phase_bands,
    phase_legend_handles,
    plot_corner_numbering,
)
from suralp_env.rollout import WalkRecord, contact_agreement, record_walk, stance_slip


def summarise(rec: WalkRecord) -> dict[str, float]:
    """Measured figures of a scripted walk (see the issue's walk targets)."""
    plan = rec.env.plan
    c = rec.truth["com_pos"]
    slip = stance_slip(rec)
    tds = rec.touchdowns(rec.true_contact)
    planned_tds = rec.touchdowns(rec.planned_contact)
    lead = []
    for idx, foot in planned_tds:
        real = [i for i, f in tds if f == foot and abs(i - idx) < 100]
        if real:
            lead.append((idx - real[0]) * 1e3 * plan.params.dt_s)
    return {
        "fell": rec.fell,
        "distance_m": float(c[-1, 0] - c[0, 0]),
        "planned_distance_m": plan.params.planned_distance_m,
        "max_stance_slip_mm": float(1e3 * slip.max()),
        "contact_agreement_outside_30ms": contact_agreement(rec, 0.03),
        "contact_agreement_all": float(
            np.mean(np.all(rec.true_contact == rec.planned_contact, axis=1))
        ),
        "touchdown_before_plan_ms_median": float(np.median(lead)) if lead else float("nan"),
        "peak_corner_force_n": float(rec.truth["corner_forces"].max()),
    }


def plot_feet(rec: WalkRecord, path: Path) -> None:
    """Feet x and z against time over the planned phases (the paper's Fig. 3)."""
    import matplotlib.pyplot as plt

    t = rec.t_s
    feet = rec.truth["foot_pos"]
    fig, axes = plt.subplots(2, 1, figsize=(9, 5), sharex=True, layout="constrained")
    for ax, axis, name in ((axes[0], 0, "x [m]"), (axes[1], 2, "z [m]")):
        codes = phase_bands(ax, t, rec.planned_phase)
        ax.plot(t, feet[:, 0, axis], color="tab:red", label="right foot")
        ax.plot(t, feet[:, 1, axis], color="tab:blue", label="left foot")
        ax.set_ylabel(name)
    handles = axes[0].get_legend_handles_labels()[0] + phase_legend_handles(codes, "planned")
    fig.legend(handles=handles, loc="outside lower center", ncol=5, fontsize=8, frameon=False)
    axes[1].set_xlabel("time [s]")
    fig.suptitle("Feet trajectories (cf. the paper's Fig. 3)")
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_corner_forces(rec: WalkRecord, path: Path, estimated: np.ndarray | None = None) -> None:
    """True corner normal forces per foot; with ``estimated`` (n, 8), both.

    The y-axis follows `corner_force_ylim`, as the estimator's Figs. 4-7 do.
    """
    import matplotlib.pyplot as plt

    t = rec.t_s
    f = rec.truth["corner_forces"]
    k = f.shape[1] // 2
    ylim = corner_force_ylim(f, *(() if estimated is None else (estimated,)))
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True, sharey=True, layout="constrained")
    for foot, (ax, name) in enumerate(zip(axes, ("right", "left"), strict=True)):
        codes = phase_bands(ax, t, rec.planned_phase)
        for c in range(k):
            (line,) = ax.plot(t, f[:, foot * k + c], lw=0.8, label=f"corner {'RL'[foot]}{c + 1}")
            if estimated is not None:
                ax.plot(t, estimated[:, foot * k + c], lw=0.8, ls="--", color=line.get_color())
        ax.set_ylabel(f"{name} foot, true [N]")
        ax.set_ylim(*ylim)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.legend(handles=phase_legend_handles(codes, "planned"), loc="outside lower center",
               ncol=4, fontsize=7, frameon=False)  # fmt: skip
    axes[1].set_xlabel("time [s]")
    fig.suptitle("True corner normal forces (cf. the layout of the paper's Figs. 4-5)")
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_gif(path: Path, seed: int = 0, fps: int = 10, size=(320, 240)) -> None:
    """Replay the scripted walk with the tracking camera and write an animated GIF."""
    import gymnasium as gym
    import imageio.v2 as imageio

    import suralp_env  # noqa: F401

    env = gym.make("SuralpWalk-v0", render_mode="rgb_array", width=size[0], height=size[1])
    env.reset(seed=seed)
    every = max(1, int(round(1.0 / (fps * env.unwrapped.dt))))
    frames = [env.render()]
    still_at = int(round(2.6 / env.unwrapped.dt))  # mid single support, for the README
    k = 0
    bar = tqdm(total=env.spec.max_episode_steps, desc="gif", unit="step")
    while True:
        _, _, term, trunc, _ = env.step(np.zeros(12, dtype=np.float32))
        k += 1
        bar.update()
        if k % every == 0:
            frames.append(env.render())
        if k == still_at:
            imageio.imwrite(path.with_suffix(".png"), frames[-1])
        if term or trunc:
            break
    bar.close()
    env.close()
    # imageio's pillow writer takes the frame duration in ms (1 / fps gave 0: full speed)
    imageio.mimsave(path, frames, duration=1000.0 / fps, loop=0)


def main(argv: list[str] | None = None) -> int:
    ap = parser("suralp_env.tools.walk", __doc__)
    ap.add_argument(
        "--out",
        default="out/walk",
        help="output folder (docs/media: the README's committed figures)",
    )
    ap.add_argument("--seed", type=int, default=0, help="the walk's reset seed")
    ap.add_argument("--no-video", action="store_true", help="skip the GIF")
    args = ap.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    import matplotlib

    matplotlib.use("Agg")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    rec = record_walk(seed=args.seed, progress=True)
    sim_s = time.perf_counter() - t0
    summary = summarise(rec)
    summary["wall_time_s"] = sim_s
    plot_feet(rec, out / "feet_trajectories.png")
    plot_corner_forces(rec, out / "true_corner_forces.png")
    plot_corner_numbering(rec.env.robot.contact_points_in_foot, out / "corner_numbering.png")
    if not args.no_video:
        write_gif(out / "walk.gif", seed=args.seed)
    (out / "walk_summary.json").write_text(json.dumps(summary, indent=2))
    for key, value in summary.items():
        print(f"{key:34s} {value:.4g}" if isinstance(value, float) else f"{key:34s} {value}")
    print(f"wrote {out}/")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
