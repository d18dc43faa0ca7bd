"""The QP stages of `ContactForceEstimator.update` (``pipeline.py``): QP 1 (the foot
wrenches), the CoPs, QP 2 (the corner forces), and the pseudo-inverse baseline's
violation report. Each takes the estimator ``est`` for its config, QP builders,
solver and feet (`feet.FeetGeometry`).
"""

from __future__ import annotations

import numpy as np

from .feet import com_share_left, cop_of
from .qp import SIDE
from .sample import unloaded_note


def foot_wrenches(
    est, contact: tuple[bool, bool], kin, target: np.ndarray, rows, active: list[str]
) -> tuple[list[float], tuple[int, ...], float, str | None]:
    """QP 1 (or its unconstrained minimiser for ``method='pinv'``).

    Returns the solution's values (6 per foot in the problem), the problem's feet,
    the solver time [us] and None, or a failure reason in place of None. Appends the
    active rows' names to ``active``."""
    cfg = est.config
    if cfg.dynamics == "effort-aware":
        prob, feet = est.qp1.build_from_rows(contact, *rows)
    else:
        share = (
            com_share_left(kin.feet_pos_rel_com)
            if cfg.ds_com_share_weight > 0 and contact == (True, True)
            else None
        )
        prob, feet = est.qp1.build(
            contact, kin.feet_pos_rel_com, kin.feet_rot, target, share,
            cfg.ds_com_share_weight,
        )  # fmt: skip
    if cfg.method == "pinv":
        return est.qp1.unconstrained(prob).tolist(), feet, 0.0, None
    res = est.solver.solve(prob)
    if not res.found:
        return [], feet, res.solve_time_us, f"QP 1 failed: {res.status}"
    add_active(active, res, prob)
    return res.x.tolist(), feet, res.solve_time_us, None


def foot_cops(
    est, contact: tuple[bool, bool], x: list[float], feet: tuple[int, ...],
    wrench_f: np.ndarray, cop: np.ndarray, notes: list[str], violated: list[str],
) -> list[int]:  # fmt: skip
    """Write each flagged foot's wrench from QP 1's solution ``x`` into ``wrench_f``
    (2, 6) and its CoP into ``cop`` (4,) [m, foot frame]; a flagged foot carrying at
    most ``min_force_n`` gets a note instead. Returns the loaded feet."""
    cfg = est.config
    loaded: list[int] = []
    for k, i in enumerate(feet):
        if not contact[i]:
            continue
        w = x[6 * k : 6 * k + 6]
        wrench_f[i] = w
        if cfg.method == "pinv":
            violated += pinv_violations(est, i, wrench_f[i])
        if abs(w[2]) <= cfg.min_force_n:
            notes.append(unloaded_note(i))
            continue
        cop[2 * i], cop[2 * i + 1] = cop_of(w, cfg.paper_cop_sign)
        loaded.append(i)
    return loaded


def corner_forces(
    est, loaded: list[int], wrench_f: np.ndarray, cop: np.ndarray, corners: np.ndarray,
    active: list[str], violated: list[str],
) -> tuple[float, str | None]:  # fmt: skip
    """Corner normal forces of the loaded feet into ``corners`` (n_right + n_left,)
    [N]: QP 2 (its equality solution when no bound binds), or the pseudo-inverse for
    ``pinv``. Returns the solver time [us] and None, or a failure reason."""
    cfg, sl = est.config, est.feet.slices
    if cfg.method == "pinv":
        for i in loaded:
            f = est.qp2.pseudo_inverse(i, float(wrench_f[i, 2]), cop[2 * i : 2 * i + 2])
            corners[sl[i]] = f
            violated += [
                f"{SIDE[i]}.corner{j + 1}>=0" for j in np.flatnonzero(f < -cfg.violation_tol)
            ]
        return 0.0, None
    feet2 = tuple(loaded)
    cop2 = est.feet.project(cop, loaded) if cfg.project_cop_into_hull else cop
    prob2 = est.qp2.build(feet2, wrench_f[:, 2], cop2)
    f = est.qp2.equality_solution(feet2) if cfg.qp2_fast_path else None
    us = 0.0
    if f is None or min(f.tolist()) < 0.0:  # bounds matter: solve the QP
        res2 = est.solver.solve(prob2)
        us = res2.solve_time_us
        if not res2.found:
            return us, f"QP 2 failed: {res2.status}"
        f = res2.x
        add_active(active, res2, prob2)
    if len(loaded) == 2:
        corners[:] = f
    else:
        corners[sl[loaded[0]]] = f
    return us, None


# ----------------------------------------------------------------- helpers
def pinv_violations(est, i: int, w: np.ndarray) -> list[str]:
    """QP 1 rows the foot-frame wrench ``w`` (6,) violates (pinv baseline only)."""
    tol = est.config.violation_tol
    rows = est.qp1.foot_rows[i]
    g = rows.matrix @ w
    out = [f"{SIDE[i]}.{rows.names[j]}" for j in np.flatnonzero(g > tol)]
    if float(w[2]) > tol:
        p = np.array(cop_of(w.tolist(), est.config.paper_cop_sign))
        if est.feet.outside_hull(i, p, tol):
            out.append(f"{SIDE[i]}.cop_in_hull")
    return out


def add_active(active: list[str], res, prob) -> None:
    """Append the names of the rows active at the solution ``res`` of ``prob``."""
    idx = res.active.nonzero()[0]
    if idx.size:
        active += [prob.names[j] for j in idx.tolist()]
