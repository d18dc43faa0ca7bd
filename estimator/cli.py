"""Command line: run the estimator over a recorded sample log.

    python -m estimator run LOG.npz --model MODEL.xml --out EST.npz [--preset paper]

The model is any MJCF/MJB with a free-floating base. Element names default to the
SURALP model's (free joint ``root``, IMU site ``imu``, foot sites ``right_sole`` and
``left_sole``, Table I contact points); the joint order comes from the log's
``joint_names`` key if present, else ``--joints``, else the SURALP order.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from collections.abc import Sequence

import mujoco
import numpy as np

from .config import PRESETS, EstimatorConfig
from .pipeline import ContactForceEstimator
from .robot import RobotDescription
from .sample import load_samples, save_estimates

_LEG = ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
DEFAULT_JOINTS = tuple(f"{s}_{j}" for s in ("right", "left") for j in _LEG)
DEFAULT_CORNERS = "-0.110,0.0675;0.122,0.0675;-0.110,-0.0675;0.122,-0.0675"


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m estimator", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="estimate contact forces over a sample log (.npz)")
    r.add_argument("log", help="input sample log (.npz, see docs/estimator.md)")
    r.add_argument("--model", required=True, help="robot model (MJCF .xml or .mjb)")
    r.add_argument("--out", required=True, help="output estimates (.npz)")
    r.add_argument("--preset", default="paper", choices=sorted(PRESETS))
    r.add_argument("--solver", default=None, help="daqp | osqp | qpsolvers:<name>")
    r.add_argument("--root-joint", default="root")
    r.add_argument("--joints", default=None, help="comma-separated joint names, log order")
    r.add_argument("--imu-site", default="imu")
    r.add_argument("--foot-sites", default="right_sole,left_sole", help="right,left")
    r.add_argument("--contact-points", default=DEFAULT_CORNERS,
                   help="'x,y;x,y;...' [m] in the foot frame (both feet)")  # fmt: skip
    r.add_argument("--friction", type=float, default=0.8)
    r.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                   help="override an EstimatorConfig field, e.g. --set qp2_mode=exact")  # fmt: skip
    return p


def _override(cfg: EstimatorConfig, items: Sequence[str]) -> EstimatorConfig:
    types = {f.name: f.type for f in dataclasses.fields(cfg)}
    changes = {}
    for item in items:
        key, _, raw = item.partition("=")
        if key not in types:
            raise SystemExit(f"--set: unknown config field {key!r}")
        cur = getattr(cfg, key)
        if isinstance(cur, bool):
            changes[key] = raw.lower() in ("1", "true", "yes", "on")
        elif isinstance(cur, float):
            changes[key] = float(raw)
        else:
            changes[key] = raw
    return dataclasses.replace(cfg, **changes)


def run(args: argparse.Namespace) -> int:
    """The ``run`` command; returns the process exit code."""
    log = load_samples(args.log)
    if args.model.endswith(".mjb"):
        model = mujoco.MjModel.from_binary_path(args.model)
    else:
        model = mujoco.MjModel.from_xml_path(args.model)
    joints = tuple(args.joints.split(",")) if args.joints else (log.joint_names or DEFAULT_JOINTS)
    corners = np.array([[float(v) for v in p.split(",")] for p in args.contact_points.split(";")])
    robot = RobotDescription.from_mujoco(
        model, root_joint=args.root_joint, joint_names=joints, imu_site=args.imu_site,
        foot_sites=tuple(args.foot_sites.split(",")), contact_points_in_foot=corners,
        friction=args.friction,
    )  # fmt: skip
    cfg = EstimatorConfig.preset(args.preset)
    if args.solver:
        cfg = dataclasses.replace(cfg, solver=args.solver)
    cfg = _override(cfg, args.set)
    est = ContactForceEstimator(robot, cfg)
    t0 = time.perf_counter()
    out = [est.update(s) for s in log.samples]
    wall = time.perf_counter() - t0
    save_estimates(args.out, out)
    found = sum(e.found for e in out)
    med = float(np.median([e.update_time_us for e in out])) if out else 0.0
    print(f"{len(out)} samples, {found} found, median update {med:.1f} us, "
          f"total {wall:.2f} s -> {args.out}")  # fmt: skip
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.command == "run":
        return run(args)
    return 2  # pragma: no cover - argparse rejects unknown commands


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
