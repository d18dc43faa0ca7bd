"""A small soak and fuzz run (the long one: ``python -m wrappers.tools.soak``)."""

import numpy as np
import pytest

from wrappers.sensed import ForceSensorArray, ForceSensorModel
from wrappers.tools.soak import rss_summary, soak


@pytest.mark.slow
def test_soak_survives_random_actions_pushes_resets_and_bad_inputs():
    c = soak(4000, seed=3, glitch_p=0.1, bad_action_p=0.02, rebuild_every=6)
    assert c["steps"] == 4000 and c["non_finite_obs"] == 0
    assert all(n > 0 for n in c["steps_by_kind"].values())
    # every kind of bad input happened, and each got its documented reaction
    assert c["bad_actions"] > 20 and c["reset_needed"] > 0 and c["rebuilds"] > 0
    assert c["glitches"] > 50 and c["estimator_failures"] > 0
    # no runaway memory: growth over the soak itself (alone it grows ~30 MB, 294 -> 322 MB).
    # Not the absolute RSS, which in the suite's one process is every earlier test's too.
    assert rss_summary(c["rss"])["rss_max_mb"] - c["rss"][0][1] < 500


def test_a_non_finite_load_cell_input_holds_the_previous_one():
    model = ForceSensorModel(lag_s=0.002)
    arr = ForceSensorArray(model, 2, 1e-3)
    clean = ForceSensorArray(model, 2, 1e-3)
    x = np.array([[100.0, 50.0], [110.0, 60.0], [120.0, 70.0]])
    bad = x.copy()
    bad[1, 0] = np.nan
    got = arr.read(bad, np.arange(3) * 1e-3, np.random.default_rng(0))
    held = x.copy()
    held[1, 0] = 100.0  # the previous input of that sensor
    want = clean.read(held, np.arange(3) * 1e-3, np.random.default_rng(0))
    np.testing.assert_array_equal(got, want)
    assert arr.glitches == 1 and np.isfinite(arr.read(x, np.arange(3) * 1e-3, None)).all()
