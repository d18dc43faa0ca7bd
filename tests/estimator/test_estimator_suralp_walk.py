"""The estimator on the scripted SURALP walk, against the simulator's truth.

Bounds are set from the figures measured by ``python -m estimator.tools.walk_accuracy``
(docs/results/estimator_accuracy.md) with some margin: paper corner RMSE 5.05%
of mg, total F_z RMSE 16.3 N (paper) vs 5.1 N (full-dynamics), single-support
CoP RMSE away from touchdowns 5.3 mm (paper) vs 2.5 mm (full-dynamics).
"""

import numpy as np
import pytest

from estimator import EstimatorConfig
from estimator.tools.walk_accuracy import accuracy, after_touchdown_mask, run_variant
from wrappers.suralp import suralp_robot

pytestmark = pytest.mark.slow
MG = 114.0 * 9.81


@pytest.fixture(scope="module")
def outputs(paper_walk):
    robot = suralp_robot(paper_walk.env)
    return {
        p: run_variant(robot, EstimatorConfig.preset(p), paper_walk)
        for p in ("paper", "full-dynamics")
    }


def total_fz_rmse(out, rec):
    err = out["corner_raw"].sum(axis=1) - rec.truth["corner_forces"].sum(axis=1)
    return float(np.sqrt(np.mean(err**2)))


def test_paper_preset_accuracy(outputs, paper_walk):
    acc = accuracy(outputs["paper"], paper_walk, MG)
    assert acc["corner_rmse_pct_mg_all"] < 6.0
    assert acc["share_not_found"] == 0.0
    assert acc["share_negative_force"] == 0.0 and acc["share_cop_outside_hull"] == 0.0
    assert total_fz_rmse(outputs["paper"], paper_walk) < 0.02 * MG
    # the paper's Figs. 6-7: the Kalman output starts from zero
    assert np.all(outputs["paper"]["corner"][0] < 0.2 * outputs["paper"]["corner_raw"][0] + 1)


def test_full_dynamics_beats_paper_on_what_it_models(outputs, paper_walk):
    """Leg inertia and H_dot: the total ground force and the single-support CoP."""
    paper, full = outputs["paper"], outputs["full-dynamics"]
    assert total_fz_rmse(full, paper_walk) < 0.5 * total_fz_rmse(paper, paper_walk)
    assert total_fz_rmse(full, paper_walk) < 0.006 * MG
    a_paper = accuracy(paper, paper_walk, MG)
    a_full = accuracy(full, paper_walk, MG)
    assert a_full["cop_rmse_ss_mm_excl_td"] < 4.0
    assert a_full["cop_rmse_ss_mm_excl_td"] < 0.7 * a_paper["cop_rmse_ss_mm_excl_td"]


def test_touchdown_mask_covers_50_ms(paper_walk):
    mask = after_touchdown_mask(paper_walk.true_contact, 0.001)
    n_td = len(paper_walk.touchdowns(paper_walk.true_contact))
    assert n_td >= 10
    assert mask.sum() <= 50 * n_td


def test_com_share_prior(paper_walk):
    """The paper's suggestion: the CoM between the feet sets the DS split prior."""
    from estimator.pipeline import _com_share_left

    feet = np.array([[0.0, -0.09, -0.7], [0.0, 0.09, -0.7]])  # CoM midway
    assert _com_share_left(feet) == pytest.approx(0.5)
    assert _com_share_left(feet - [0, -0.09, 0]) == pytest.approx(0.0)  # above the right
    assert _com_share_left(feet - [0, 0.2, 0]) == 1.0  # beyond the left foot: clipped
    robot = suralp_robot(paper_walk.env)
    base = run_variant(robot, EstimatorConfig.preset("paper"), paper_walk)
    prior = run_variant(robot, EstimatorConfig.preset("paper", ds_com_share_weight=0.1),
                        paper_walk)  # fmt: skip
    a0, a1 = accuracy(base, paper_walk, MG), accuracy(prior, paper_walk, MG)
    # measured: double-support corner RMSE 68.8 -> 64.6 N; single support unchanged
    assert a1["corner_rmse_n_ds"] < a0["corner_rmse_n_ds"] - 2.0
    assert a1["corner_rmse_n_ss"] == pytest.approx(a0["corner_rmse_n_ss"], rel=0.01)
