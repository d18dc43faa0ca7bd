"""Building the two QPs (kept apart from solving them, see ``solvers.py``).

QP 1 (paper eqs. (1)-(13), corrected): per foot in contact, the wrench ``w_i`` =
[F_i, M_i] minimising ``||C N - d||^2 + N^T W N`` subject to the foot's constraint rows
(``constraints.py``), where ``C N = d`` is ``sum F_i = m (c_ddot - g)`` and
``sum (f_i x F_i + M_i) = H_dot`` (world axes; f_i: foot origin minus CoM; M_i about
the foot origin). In qpsolvers form ``P = 2 (C^T C + W)``, ``q = -2 C^T d``
(paper-notes item 1; ``literal_cost=True`` uses the paper's ``q = -C^T d``, which halves
every force). The swing foot's variables are dropped (item 6);
``swing_as_equalities=True`` keeps them, zeroed by equalities, as (5)-(8) do.

Implementation choice: the variables are each foot's wrench in its own foot frame
(world wrench = ``R_i w_i``). With ``W = w I`` this has exactly the optimum of the
paper's world-axes N (``||R w|| = ||w||``), and it makes every constraint row constant,
so only P and q change between samples.

QP 2 (eqs. (15)-(21), corrected, item 4's index fixed): corner normal forces
``f >= 0`` of the loaded feet, reproducing each ``F_z`` and CoP. The feet are
independent (block-diagonal), solved as one QP as the paper does. ``mode`` selects the
paper's weighted cost, the same with the moment rows scaled by the half extents of the
contact points, or the three equalities solved exactly with a minimum-norm cost (item 7).

Problem form (DAQP's): ``min 1/2 x^T P x + q^T x`` s.t. ``lower <= [x[:nb]; A x] <= upper``,
rows with ``sense == 5`` are equalities; the first ``nb`` bounds act on the variables
(``nb`` is 0 or n). ``INF`` = 1e30 stands for "no bound".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .constraints import ConstraintRows
from .errors import ConfigError
from .views import RebindsViews

INF = 1e30
EQ = 5
SIDE = ("R", "L")
_WRENCH = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")


@dataclass
class QuadraticProblem:
    """A QP whose arrays its builder overwrites at every build.

    Attributes:
        P: (n,n) Hessian. q: (n,) gradient.
        A: (m,n) constraint rows. lower, upper: (nb+m,) bounds on [x[:nb]; A x].
        sense: (nb+m,) intc, ``EQ`` (5) for equalities, else 0.
        nb: number of variable bounds (0 or n).
        key: hashable structure id (same key: same shapes, sparsity and constraint
            matrix; persistent solvers cache on it).
        names: nb+m names of the bound and constraint rows.
        var_names: n variable names.
    """

    P: np.ndarray
    q: np.ndarray
    A: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    sense: np.ndarray
    nb: int
    key: tuple
    names: tuple[str, ...]
    var_names: tuple[str, ...]


class FootWrenchQP(RebindsViews):
    """Builder of QP 1, one cached problem per contact pattern.

    Args:
        rows: constraint rows on the foot-frame wrench (``constraints.py``), one set
            for both feet or a (right, left) pair (feet with different contact points).
        weight: W = weight * I (on N and N*m alike), > 0.
        literal_cost: the paper's (13) literally (linear term missing its factor 2).
        swing_as_equalities: keep the swing foot's six variables zeroed by equalities,
            with its constraint rows (the paper's (5)-(8), (11)); degenerate.
    """

    def __init__(
        self,
        rows: ConstraintRows | tuple[ConstraintRows, ConstraintRows],
        weight: float = 0.01,
        *,
        literal_cost: bool = False,
        swing_as_equalities: bool = False,
    ) -> None:
        if not weight > 0:
            raise ConfigError(f"QP 1 weight must be > 0, got {weight}")
        pair = rows if isinstance(rows, tuple) else (rows, rows)
        if len(pair) != 2:
            raise ConfigError(f"QP 1 rows: one set or a (right, left) pair, got {len(pair)}")
        self.foot_rows: tuple[ConstraintRows, ConstraintRows] = pair
        self.rows = pair[0]
        self.weight = float(weight)
        self.linear_factor = 1.0 if literal_cost else 2.0
        self.swing_as_equalities = swing_as_equalities
        self._cache: dict[tuple[bool, bool], tuple] = {}

    def feet_in_problem(self, contact: tuple[bool, bool]) -> tuple[int, ...]:
        """Feet (0 right, 1 left) whose variables the problem holds, in order."""
        if self.swing_as_equalities and (contact[0] or contact[1]):
            return (0, 1)
        return tuple(i for i in (0, 1) if contact[i])

    def _make(self, contact: tuple[bool, bool]) -> tuple:
        feet = self.feet_in_problem(contact)
        nv = 6 * len(feet)
        counts = [self.foot_rows[i].matrix.shape[0] for i in feet]
        r_all = sum(counts)
        swing = [k for k, i in enumerate(feet) if not contact[i]]
        m = r_all + 6 * len(swing)
        a = np.zeros((m, nv))
        lower, upper = np.full(m, -INF), np.zeros(m)
        sense = np.zeros(m, dtype=np.intc)
        names: list[str] = []
        r0 = 0
        for k, i in enumerate(feet):
            g = self.foot_rows[i].matrix
            a[r0 : r0 + g.shape[0], 6 * k : 6 * k + 6] = g
            r0 += g.shape[0]
            names += [f"{SIDE[i]}.{n}" for n in self.foot_rows[i].names]
        for j, k in enumerate(swing):
            rows = slice(r_all + 6 * j, r_all + 6 * j + 6)
            a[rows, 6 * k : 6 * k + 6] = np.eye(6)
            lower[rows], sense[rows] = 0.0, EQ
            names += [f"{SIDE[feet[k]]}.swing_zero{c}" for c in range(6)]
        prob = QuadraticProblem(
            P=np.zeros((nv, nv)), q=np.zeros(nv), A=a, lower=lower, upper=upper, sense=sense,
            nb=0, key=("qp1", contact, self.swing_as_equalities, id(self)), names=tuple(names),
            var_names=tuple(f"{SIDE[i]}.{v}" for i in feet for v in _WRENCH),
        )  # fmt: skip
        entry = (prob, feet, _diagonal(prob.P))
        self._cache[contact] = entry
        return entry

    def _bind_views(self) -> None:
        """Each cached problem's diagonal view of its P, added to in place."""
        self._cache = {
            k: (prob, feet, _diagonal(prob.P)) for k, (prob, feet, _) in self._cache.items()
        }

    def build(
        self,
        contact: tuple[bool, bool],
        feet_pos_rel_com: np.ndarray,
        feet_rot: np.ndarray,
        target: np.ndarray,
        share_left: float | None = None,
        share_weight: float = 0.0,
    ) -> tuple[QuadraticProblem, tuple[int, ...]]:
        """Fill QP 1 for one sample.

        Args:
            contact: (right, left) flags, at least one True.
            feet_pos_rel_com: (2,3) [m] foot origins minus CoM, world axes.
            feet_rot: (2,3,3) world <- foot rotations.
            target: (6,) d = [m (c_ddot - g) (N), H_dot about the CoM (N*m)], world.
            share_left: in double support, a prior share of the vertical load on the
                left foot (the paper's suggestion: from the CoM position between the
                feet); adds ``share_weight * (s F_zR - (1 - s) F_zL)^2`` to the cost.
            share_weight: weight of that prior [1/N^2 relative to the wrench rows].

        Returns:
            the problem (variables: foot-frame ``[F, M]`` per foot) and its feet.
        """
        entry = self._cache.get(contact)
        prob, feet, diag = entry if entry is not None else self._make(contact)
        # C (6, 6 n_feet) built in plain floats (cheaper than many tiny numpy writes):
        # per foot the columns [R, 0; f x R, R] map the foot-frame wrench to the world
        # force and the moment about the CoM.
        rows: list[list[float]] = [[], [], [], [], [], []]
        zero3 = [0.0, 0.0, 0.0]
        for i in feet:
            r0, r1, r2 = feet_rot[i].tolist()
            x, y, z = feet_pos_rel_com[i].tolist()
            rows[0] += r0 + zero3
            rows[1] += r1 + zero3
            rows[2] += r2 + zero3
            rows[3] += [y * r2[0] - z * r1[0], y * r2[1] - z * r1[1], y * r2[2] - z * r1[2]] + r0
            rows[4] += [z * r0[0] - x * r2[0], z * r0[1] - x * r2[1], z * r0[2] - x * r2[2]] + r1
            rows[5] += [x * r1[0] - y * r0[0], x * r1[1] - y * r0[1], x * r1[2] - y * r0[2]] + r2
        c = np.array(rows)
        np.matmul(c.T, c, out=prob.P)
        if share_left is not None and share_weight > 0 and feet == (0, 1):
            # world F_z of foot i is row 2 of R_i times its foot-frame force
            a = np.zeros(12)
            a[0:3] = share_left * feet_rot[0][2]
            a[6:9] = -(1.0 - share_left) * feet_rot[1][2]
            prob.P += share_weight * np.outer(a, a)
        diag += self.weight
        prob.P *= 2.0
        np.matmul(target, c, out=prob.q)
        prob.q *= -self.linear_factor
        return prob, feet

    def build_from_rows(
        self, contact: tuple[bool, bool], g: np.ndarray, b: np.ndarray
    ) -> tuple[QuadraticProblem, tuple[int, ...]]:
        """Fill QP 1 from generic weighted rows instead of the centroidal ones.

        Minimises ``||sum_i g_i w_i - b||^2 + w ||N||^2`` over the foot-frame wrenches
        ``w_i`` of the feet in contact, with the same constraint rows as `build`
        (the effort-aware variant, ``effort.py``).

        Args:
            contact: (right, left) flags, at least one True.
            g: (2, m, 6) per foot the (already weighted) columns of its wrench.
            b: (m,) the (already weighted) right-hand side.
        """
        entry = self._cache.get(contact)
        prob, feet, diag = entry if entry is not None else self._make(contact)
        c = np.concatenate([g[i] for i in feet], axis=1)
        np.matmul(c.T, c, out=prob.P)
        diag += self.weight
        prob.P *= 2.0
        np.matmul(b, c, out=prob.q)
        prob.q *= -self.linear_factor
        return prob, feet

    @staticmethod
    def unconstrained(prob: QuadraticProblem) -> np.ndarray:
        """Minimiser (n,) of the cost alone (the pseudo-inverse baseline)."""
        return np.linalg.solve(prob.P, -prob.q)


def _diagonal(p: np.ndarray) -> np.ndarray:
    """The diagonal of a C-contiguous square ``p`` as a writable view (n,)."""
    return p.reshape(-1)[:: p.shape[0] + 1]


class CornerForceQP:
    """Builder of QP 2 for the loaded feet, one cached problem per pattern.

    Args:
        points: [m] contact points of [right, left] feet, foot frames: a (2,n,2) array
            or a pair of (n_right,2) and (n_left,2) arrays; the variables of a problem
            are the corner forces of its feet in order, ``n_i`` per foot.
        mode: ``"weighted"`` (paper: min ||C f - d||^2 + w ||f||^2 s.t. sum f = F_z and
            f >= 0, C the x/y rows of (18)), ``"scaled"`` (the same, the moment rows
            divided by the half extents of the contact points) or ``"exact"`` (sum,
            x- and y-moment as equalities, min w ||f||^2, f >= 0).
        weight: w > 0.
    """

    MODES = ("weighted", "scaled", "exact")

    def __init__(self, points: np.ndarray, mode: str = "weighted", weight: float = 0.01) -> None:
        if mode not in self.MODES:
            raise ConfigError(f"unknown QP 2 mode {mode!r}; expected one of {self.MODES}")
        if not weight > 0:
            raise ConfigError(f"QP 2 weight must be > 0, got {weight}")
        self.points = (np.asarray(points[0], dtype=float), np.asarray(points[1], dtype=float))
        self.counts = (len(self.points[0]), len(self.points[1]))
        self.mode, self.weight = mode, float(weight)
        self._cache: dict[tuple[int, ...], tuple] = {}
        self._pinv: list[np.ndarray] = []
        for pts in self.points:
            self._pinv.append(np.linalg.pinv(np.vstack([np.ones(len(pts)), pts.T])))

    def _make(self, feet: tuple[int, ...]) -> tuple:
        nf, w = len(feet), self.weight
        nv = sum(self.counts[i] for i in feet)
        p = np.zeros((nv, nv))
        ct = np.zeros((nv, 2 * nf))  # C^T (weighted / scaled)
        scale = np.ones((nf, 2))
        meq = 3 if self.mode == "exact" else 1
        a = np.zeros((meq * nf, nv))
        names = [f"{SIDE[i]}.corner{j + 1}>=0" for i in feet for j in range(self.counts[i])]
        v0 = 0
        for k, i in enumerate(feet):
            pts = self.points[i]
            n = len(pts)
            blk = slice(v0, v0 + n)
            v0 += n
            if self.mode == "scaled":
                scale[k] = 2.0 / (pts.max(axis=0) - pts.min(axis=0))
            cm = pts.T * scale[k][:, None]
            if self.mode == "exact":
                p[blk, blk] = 2.0 * w * np.eye(n)
                a[3 * k : 3 * k + 3, blk] = np.vstack([np.ones(n), pts.T])
                names += [f"{SIDE[i]}.sum", f"{SIDE[i]}.moment_x", f"{SIDE[i]}.moment_y"]
            else:
                p[blk, blk] = 2.0 * (cm.T @ cm + w * np.eye(n))
                ct[blk, 2 * k : 2 * k + 2] = cm.T
                a[k, blk] = 1.0
                names.append(f"{SIDE[i]}.sum")
        m = a.shape[0]
        lower = np.concatenate([np.zeros(nv), np.zeros(m)])
        upper = np.concatenate([np.full(nv, INF), np.zeros(m)])
        sense = np.concatenate([np.zeros(nv), np.full(m, EQ)]).astype(np.intc)
        prob = QuadraticProblem(
            P=p, q=np.zeros(nv), A=a, lower=lower, upper=upper, sense=sense, nb=nv,
            key=("qp2", feet, self.mode, id(self)), names=tuple(names),
            var_names=tuple(f"{SIDE[i]}.f{j + 1}" for i in feet for j in range(self.counts[i])),
        )  # fmt: skip
        # Equality-constrained minimiser (bounds ignored) as one linear map of
        # rhs = [d (weighted/scaled) or nothing, equality right-hand sides]: from the KKT
        # system [[P, A^T], [A, 0]] [x; nu] = [-q; b], with q = -2 C^T d.
        kkt = np.block([[p, a.T], [a, np.zeros((m, m))]])
        kinv = np.linalg.inv(kkt)[:nv]
        if self.mode == "exact":
            lin = kinv[:, nv:]
        else:
            lin = np.hstack([2.0 * kinv[:, :nv] @ ct, kinv[:, nv:]])
        rhs = np.zeros(lin.shape[1])
        entry = (prob, ct, scale.reshape(-1), lin, rhs)
        self._cache[feet] = entry
        return entry

    def equality_solution(self, feet: tuple[int, ...]) -> np.ndarray:
        """Minimiser (sum of the feet's n_i,) of the last built QP 2 without its ``f >= 0``
        bounds.

        If it has no negative entry it is the QP's solution (the KKT conditions hold
        with zero bound multipliers), which saves a solver call.
        """
        _, _, _, lin, rhs = self._cache[feet]
        return lin @ rhs

    def build(self, feet: tuple[int, ...], fz: np.ndarray, cop: np.ndarray) -> QuadraticProblem:
        """Fill QP 2.

        Args:
            feet: loaded feet (0 right, 1 left), in order; variables ``n_i`` per foot.
            fz: (2,) [N] normal force per foot [right, left]; cop: (4,) [m] foot frames.
        """
        entry = self._cache.get(feet)
        prob, ct, scale, _, rhs = entry if entry is not None else self._make(feet)
        nv = prob.nb
        lower, upper = prob.lower, prob.upper
        if self.mode == "exact":
            for k, i in enumerate(feet):
                f = float(fz[i])
                r = 3 * k
                rhs[r], rhs[r + 1], rhs[r + 2] = f, f * cop[2 * i], f * cop[2 * i + 1]
            lower[nv:] = rhs
            upper[nv:] = rhs
        else:
            nf = len(feet)
            for k, i in enumerate(feet):
                f = float(fz[i])
                rhs[2 * k] = f * cop[2 * i] * scale[2 * k]
                rhs[2 * k + 1] = f * cop[2 * i + 1] * scale[2 * k + 1]
                rhs[2 * nf + k] = lower[nv + k] = upper[nv + k] = f
            np.matmul(ct, rhs[: 2 * nf], out=prob.q)
            prob.q *= -2.0
        return prob

    def pseudo_inverse(self, foot: int, fz: float, cop: np.ndarray) -> np.ndarray:
        """Baseline of the paper's ref. [18]: ``f = pinv([1; x; y]) F_z [1, x_cop, y_cop]``
        (n_i,) [N] for one foot, without f >= 0."""
        return self._pinv[foot] @ np.array([fz, fz * cop[0], fz * cop[1]])
