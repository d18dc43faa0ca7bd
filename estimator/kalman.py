"""The paper's smoother: an independent random-walk Kalman filter per corner force.

Model (the paper: zero input, identity process and measurement matrices, zero initial
state): ``x_k = x_{k-1} + w_k``, ``z_k = x_k + v_k`` with ``w ~ N(0, Q)``,
``v ~ N(0, R)``. Q and R are unstated in the paper; the defaults Q = 1 N^2 and
R = 100 N^2 give a steady-state gain of 0.095 (a ~10 ms time constant at 1 kHz).

``P_0 = inf`` states no prior at all: the first update takes its measurement as the
state (gain 1, posterior variance R), the limit of the Kalman equations as P_0 grows,
instead of a zero start the robot's standing weight contradicts.
"""

from __future__ import annotations

import math

import numpy as np


class CornerKalman:
    """Vectorised scalar random-walk Kalman filters.

    Args:
        n: number of filtered values (2n corners).
        process_var: Q [N^2] per step. measurement_var: R [N^2].
        initial_var: P_0 [N^2] of the zero initial state (0: fully trusted zero start;
            ``math.inf``: no prior, the first measurement is the state).
    """

    def __init__(
        self, n: int, process_var: float = 1.0, measurement_var: float = 100.0,
        initial_var: float = 0.0,
    ) -> None:  # fmt: skip
        if not (0 <= process_var < math.inf and 0 < measurement_var < math.inf
                and initial_var >= 0):  # fmt: skip
            raise ValueError("Kalman variances: need finite Q >= 0 and R > 0, P0 >= 0 "
                             f"(inf: no prior), got {process_var}, {measurement_var}, "
                             f"{initial_var}")  # fmt: skip
        self.q, self.r, self.p0 = float(process_var), float(measurement_var), float(initial_var)
        self.x = np.zeros(n)
        # Every corner has the same Q, R and P0, and P does not depend on the data, so
        # one scalar variance serves all of them.
        self.p = self.p0
        self._tmp = np.zeros(n)

    def reset(self) -> None:
        """Zero state, initial variance."""
        self.x[:] = 0.0
        self.p = self.p0

    @property
    def gain(self) -> float:
        """Kalman gain the next update will use (dimensionless)."""
        pm = self.p + self.q
        return 1.0 if pm == math.inf else pm / (pm + self.r)

    def update(self, z: np.ndarray) -> np.ndarray:
        """Fuse measurement ``z`` (n,) [N]; returns the state (n,) (a reused array)."""
        pm = self.p + self.q
        if pm == math.inf:  # no prior: the measurement is the state, its variance R
            self.x[:] = z
            self.p = self.r
            return self.x
        k = pm / (pm + self.r)
        np.subtract(z, self.x, out=self._tmp)
        self._tmp *= k
        self.x += self._tmp
        self.p = (1.0 - k) * pm
        return self.x
