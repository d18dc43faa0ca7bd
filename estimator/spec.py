"""A robot spec file (TOML) for the log CLI: everything the estimator must be told.

Example (paths relative to the spec file)::

    model = "robot.xml"            # MJCF or MJB
    imu_site = "imu"
    friction = 0.8
    root_joint = "root"            # optional: the only free joint is found
    joints = ["l_hip", "..."]      # optional: the log's joint columns, in order
                                   # (else the log's joint_names)
    [fixed_joints]                 # optional: joints without encoders, held at a value
    r_shoulder = 0.3
    [feet.right]                   # a site, or a body plus an offset
    site = "right_sole"
    points = [[-0.1, 0.06], [0.12, 0.06], [-0.1, -0.06], [0.12, -0.06]]
    [feet.left]
    body = "left_foot"
    pos = [0.0, 0.0, -0.04]        # optional, m; quat = [w, x, y, z] optional
    points = [[-0.1, 0.06], [0.12, 0.06], [-0.1, -0.06], [0.12, -0.06]]
"""

from __future__ import annotations

import os
import tomllib
from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np

from .errors import ConfigError
from .kinematics import FootFrame
from .robot import RobotDescription

_KEYS = {"model", "imu_site", "friction", "root_joint", "joints", "fixed_joints", "feet"}
_FOOT_KEYS = {"site", "body", "pos", "quat", "points"}


def load_spec(path: str | os.PathLike) -> dict:
    """The spec's tables, checked (ConfigError naming the file and the problem)."""
    p = Path(path)
    try:
        spec = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"robot spec {str(p)!r} not found") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"robot spec {str(p)!r}: {e}") from None
    unknown = set(spec) - _KEYS
    if unknown:
        raise ConfigError(f"robot spec {str(p)!r}: unknown keys {sorted(unknown)}")
    for key in ("model", "imu_site", "friction", "feet"):
        if key not in spec:
            raise ConfigError(f"robot spec {str(p)!r}: missing {key!r}")
    for side in ("right", "left"):
        foot = spec["feet"].get(side)
        if not isinstance(foot, dict):
            raise ConfigError(f"robot spec {str(p)!r}: missing table [feet.{side}]")
        bad = set(foot) - _FOOT_KEYS
        if bad:
            raise ConfigError(f"robot spec {str(p)!r}: [feet.{side}] unknown keys {sorted(bad)}")
        if ("site" in foot) == ("body" in foot):
            raise ConfigError(f"robot spec {str(p)!r}: [feet.{side}] needs one of site or body")
        if "points" not in foot:
            raise ConfigError(f"robot spec {str(p)!r}: [feet.{side}] needs points")
    spec["_dir"] = p.resolve().parent
    return spec


def load_model(path: str | os.PathLike) -> mujoco.MjModel:
    """An MJCF (.xml) or MJB model; ConfigError with MuJoCo's message if it fails."""
    path = str(path)
    try:
        if path.endswith(".mjb"):
            return mujoco.MjModel.from_binary_path(path)
        return mujoco.MjModel.from_xml_path(path)
    except (ValueError, OSError) as e:
        raise ConfigError(f"cannot load model {path!r}: {str(e).splitlines()[0]}") from None


def robot_from_spec(spec: dict, log_joint_names: Sequence[str] | None = None) -> RobotDescription:
    """The `RobotDescription` a spec (from `load_spec`) names; the joint order is the
    spec's ``joints`` (checked against the log's names if both are given), else the log's.
    """
    joints = spec.get("joints")
    if (
        joints is not None
        and log_joint_names is not None
        and tuple(joints) != tuple(log_joint_names)
    ):
        raise ConfigError(f"spec joints {list(joints)} differ from the log's joint_names "
                          f"{list(log_joint_names)}")  # fmt: skip
    joints = joints if joints is not None else log_joint_names
    if joints is None:
        raise ConfigError("no joint order: give joints in the spec or joint_names in the log")
    model_path = Path(spec["model"])
    if not model_path.is_absolute():
        model_path = spec["_dir"] / model_path
    model = load_model(model_path)
    frames, points = [], []
    for side in ("right", "left"):
        f = spec["feet"][side]
        if "site" in f:
            frames.append(str(f["site"]))
        else:
            frames.append(FootFrame(body=str(f["body"]), pos=tuple(f.get("pos", (0, 0, 0))),
                                    quat=tuple(f.get("quat", (1, 0, 0, 0)))))  # fmt: skip
        pts = np.asarray(f["points"], dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise ConfigError(f"[feet.{side}] points: expected [[x, y], ...], got {f['points']}")
        points.append(pts)
    return RobotDescription.from_mujoco(
        model, joint_names=tuple(joints), imu_site=str(spec["imu_site"]),
        foot_sites=tuple(frames), contact_points_in_foot=points,
        friction=float(spec["friction"]), root_joint=spec.get("root_joint"),
        fixed_joints=spec.get("fixed_joints"),
    )  # fmt: skip
