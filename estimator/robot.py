"""Robot description: mass, contact points, friction, gravity and kinematics.

The estimator needs, for each sample, the position of each foot-frame origin relative to
the centre of mass (CoM) and each foot's rotation, both in world axes, given the base
orientation and the joint angles. :class:`MujocoKinematics` (``kinematics.py``)
provides them from any MuJoCo model with a free-floating base; other kinematics
implementations only need to follow the :class:`Kinematics` protocol.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import mujoco
import numpy as np

from .errors import ConfigError, ShapeError
from .geometry import convex_hull
from .kinematics import FootFrame, FootKinematics, MujocoKinematics

__all__ = ["FootFrame", "FootKinematics", "Kinematics", "MujocoKinematics", "RobotDescription"]


class Kinematics(Protocol):
    """What the estimator needs from a kinematic model."""

    n_joints: int

    def forward(self, imu_quat: np.ndarray, joint_pos: np.ndarray) -> FootKinematics:
        """Foot poses and CoM for IMU orientation ``imu_quat`` (4,) wxyz world <- IMU
        frame and joint angles ``joint_pos`` (n_joints,) [rad]."""
        ...


@dataclass
class RobotDescription:
    """What the estimator knows about the robot.

    Attributes:
        mass: total mass [kg].
        contact_points: [m] contact points (x, y) of [right, left] foot in its foot
            frame (the sole plane is z = 0): an (n, 2) array for both feet, a (2, n, 2)
            array, or a pair of (n_right, 2) and (n_left, 2) arrays (feet that differ,
            in their points and in how many). After construction: a (2, n, 2) array
            when both feet have n points, else the pair. `foot_points` is always the
            pair; the estimator's corner vectors hold the right foot's points, then
            the left's (`corner_counts`).
        friction: Coulomb friction coefficient (dimensionless).
        gravity: (3,) [m/s^2] in world axes, default (0, 0, -9.81).
        kinematics: a :class:`Kinematics` object (e.g. :class:`MujocoKinematics`).
    """

    mass: float
    contact_points: np.ndarray
    friction: float
    kinematics: Kinematics
    gravity: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -9.81]))

    def __post_init__(self) -> None:
        raw = self.contact_points
        if isinstance(raw, (list, tuple)) and len(raw) == 2 and np.ndim(raw[0]) == 2:
            feet = [np.asarray(p, dtype=float) for p in raw]
        else:
            pts = np.asarray(raw, dtype=float)
            if pts.ndim == 2:
                pts = np.stack([pts, pts])
            if pts.ndim != 3 or pts.shape[0] != 2:
                raise ShapeError("contact_points", ("n", 2), np.shape(raw))
            feet = [pts[0], pts[1]]
        for i, foot in enumerate(feet):
            if foot.ndim != 2 or foot.shape[1] != 2:
                raise ShapeError(f"contact_points[{i}]", ("n", 2), foot.shape)
            convex_hull(foot)  # raises ConfigError if degenerate
        self.foot_points: tuple[np.ndarray, np.ndarray] = (feet[0], feet[1])
        same = feet[0].shape == feet[1].shape
        self.contact_points = np.stack(feet) if same else self.foot_points
        self.gravity = np.asarray(self.gravity, dtype=float)
        if self.gravity.shape != (3,):
            raise ShapeError("gravity", (3,), self.gravity.shape)
        if not self.mass > 0:
            raise ConfigError(f"mass must be > 0 kg, got {self.mass}")
        if not self.friction > 0:
            raise ConfigError(f"friction must be > 0, got {self.friction}")

    @property
    def corner_counts(self) -> tuple[int, int]:
        """Number of contact points of the [right, left] foot."""
        return (len(self.foot_points[0]), len(self.foot_points[1]))

    @property
    def n_corners(self) -> int:
        """Number of contact points per foot (feet with the same count; else see
        `corner_counts`).

        Raises:
            ConfigError: the feet have different numbers of contact points.
        """
        nr, nl = self.corner_counts
        if nr != nl:
            raise ConfigError(f"the feet have {nr} and {nl} contact points: no single "
                              "n_corners, use corner_counts")  # fmt: skip
        return nr

    @property
    def weight_n(self) -> float:
        """m |g| [N], the scale of the estimator's force defaults."""
        return float(self.mass * np.linalg.norm(self.gravity))

    @property
    def foot_length_m(self) -> float:
        """Largest x extent of a foot's contact points [m], the scale of the height defaults."""
        return float(max(p[:, 0].max() - p[:, 0].min() for p in self.foot_points))

    def describe(self) -> str:
        """A readable summary of what the description holds and what was found in the
        model (free joint, IMU chain, legs, fixed joints, feet, contact points)."""
        from .describe import describe_robot

        return describe_robot(self)

    @classmethod
    def from_mujoco(
        cls,
        model: mujoco.MjModel,
        *,
        joint_names: Sequence[str],
        imu_site: str,
        foot_sites: Sequence[str | FootFrame],
        contact_points_in_foot: np.ndarray,
        friction: float,
        root_joint: str | None = None,
        fixed_joints: Mapping[str, float | Sequence[float]] | None = None,
        warn_unlisted: bool = True,
    ) -> RobotDescription:
        """Description from a MuJoCo model; mass (subtree of the free-joint body) and
        gravity (``model.opt.gravity``) are read from the model.

        Args:
            contact_points_in_foot: [m] (n,2) for both feet, (2,n,2) [right, left], or
                a pair of (n_right,2) and (n_left,2) arrays.
            root_joint: the free joint's name; None finds the only free joint.
            Others: see :class:`MujocoKinematics`.
        """
        kin = MujocoKinematics(
            model,
            root_joint=root_joint,
            joint_names=joint_names,
            imu_site=imu_site,
            foot_sites=foot_sites,
            fixed_joints=fixed_joints,
            warn_unlisted=warn_unlisted,
        )
        return cls(
            mass=kin.total_mass,
            contact_points=contact_points_in_foot,
            friction=float(friction),
            kinematics=kin,
            gravity=np.array(model.opt.gravity, dtype=float),
        )
