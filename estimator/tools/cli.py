"""Command line: run the estimator over a recorded sample log.

    python -m estimator run LOG.npz --robot ROBOT.toml --out EST.npz [--preset paper]
    python -m estimator describe --robot ROBOT.toml

The robot spec (TOML, ``spec.py``) names the model (any MJCF/MJB with a free-floating
base), the IMU site, the feet (a site or a body plus an offset each, with their contact
points), the friction, the joint column order and the joints held fixed. Nothing is
assumed: a missing item is an error. Without a spec, ``--model``, ``--imu-site``,
``--foot-sites``, ``--contact-points`` and ``--friction`` give the same. The joint order
is ``--joints`` / the spec's ``joints``, else the log's ``joint_names``. Errors are one
line on stderr, exit code 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from collections.abc import Sequence

import numpy as np

from estimator.config import PRESETS, EstimatorConfig
from estimator.errors import ConfigError, EstimatorError
from estimator.pipeline import ContactForceEstimator
from estimator.robot import RobotDescription
from estimator.sample import load_samples, save_estimates
from estimator.spec import load_model, load_spec, robot_from_spec


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m estimator", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="estimate contact forces over a sample log (.npz)")
    r.add_argument("log", help="input sample log (.npz, see docs/estimator.md)")
    r.add_argument("--robot", default=None, help="robot spec (TOML, see estimator/spec.py)")
    r.add_argument("--model", default=None, help="robot model (MJCF .xml or .mjb), no spec")
    r.add_argument("--out", required=True, help="output estimates (.npz)")
    r.add_argument("--preset", default="paper", choices=sorted(PRESETS))
    r.add_argument("--solver", default=None, help="daqp | osqp | qpsolvers:<name>")
    r.add_argument("--root-joint", default=None, help="free joint (default: the only one)")
    r.add_argument("--joints", default=None, help="comma-separated joint names, log order")
    r.add_argument("--imu-site", default=None)
    r.add_argument("--foot-sites", default=None, help="right,left")
    r.add_argument("--contact-points", default=None,
                   help="'x,y;x,y;...' [m] in the foot frame (both feet)")  # fmt: skip
    r.add_argument("--friction", type=float, default=None)
    d = sub.add_parser("describe", help="print what the estimator finds in a robot spec")
    d.add_argument("--robot", required=True, help="robot spec (TOML)")
    r.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                   help="override an EstimatorConfig field, e.g. --set qp2_mode=exact")  # fmt: skip
    return p


def _override(cfg: EstimatorConfig, items: Sequence[str]) -> EstimatorConfig:
    types = {f.name: f.type for f in dataclasses.fields(cfg)}
    changes = {}
    for item in items:
        key, _, raw = item.partition("=")
        if key not in types:
            raise ConfigError(f"--set: unknown config field {key!r}")
        cur = getattr(cfg, key)
        if isinstance(cur, bool):
            changes[key] = raw.lower() in ("1", "true", "yes", "on")
        elif isinstance(cur, float):
            changes[key] = float(raw)
        else:
            changes[key] = raw
    return dataclasses.replace(cfg, **changes)


def _robot(args: argparse.Namespace, log_names) -> RobotDescription:
    if args.robot:
        spec = load_spec(args.robot)
        if args.joints:
            spec["joints"] = args.joints.split(",")
        return robot_from_spec(spec, log_names)
    need = {"--model": args.model, "--imu-site": args.imu_site, "--foot-sites": args.foot_sites,
            "--contact-points": args.contact_points, "--friction": args.friction}  # fmt: skip
    missing = [k for k, v in need.items() if v is None]
    if missing:
        raise ConfigError(f"give --robot SPEC.toml, or {', '.join(missing)}")
    joints = tuple(args.joints.split(",")) if args.joints else log_names
    if joints is None:
        raise ConfigError("no joint order: give --joints or joint_names in the log")
    try:
        corners = np.array([[float(v) for v in p.split(",")]
                            for p in args.contact_points.split(";")])  # fmt: skip
    except ValueError:
        raise ConfigError(f"--contact-points: expected 'x,y;x,y;...', got "
                          f"{args.contact_points!r}") from None  # fmt: skip
    return RobotDescription.from_mujoco(
        load_model(args.model), root_joint=args.root_joint, joint_names=joints,
        imu_site=args.imu_site, foot_sites=tuple(args.foot_sites.split(",")),
        contact_points_in_foot=corners, friction=args.friction,
    )  # fmt: skip


def run(args: argparse.Namespace) -> int:
    """The ``run`` command; returns the process exit code."""
    try:
        log = load_samples(args.log)
    except FileNotFoundError:
        raise ConfigError(f"log {args.log!r} not found") from None
    robot = _robot(args, log.joint_names)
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
    try:
        if args.command == "run":
            return run(args)
        if args.command == "describe":
            print(robot_from_spec(load_spec(args.robot), None).describe())
            return 0
    except (EstimatorError, KeyError) as e:
        msg = str(e.args[0]) if isinstance(e, KeyError) and e.args else str(e)
        print(f"error: {msg}", file=sys.stderr)
        return 2
    return 2  # pragma: no cover - argparse rejects unknown commands


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
