"""effort-aware with an unknown push on the trunk (``external_force_sigma_n``).

Truth: the simulator's corner forces while a 300 N lateral push acts on the trunk of
the standing robot; the IMU sees the push as if the feet pushed."""

import warnings

import numpy as np
import pytest

from estimator import ContactForceEstimator, EstimatorConfig, Sample
from wrappers.suralp import suralp_robot


@pytest.fixture(scope="module")
def pushed_stand():
    from suralp_env.rollout import record_walk

    return record_walk(seed=0, pushes=[(0.2, (0.0, 300.0, 0.0), 0.1)], max_episode_steps=40)


def _corner_rmse_in_push(rec, sigma):
    cfg = EstimatorConfig.preset("effort-aware", external_force_sigma_n=sigma)
    est = ContactForceEstimator(suralp_robot(rec.env), cfg)
    s, out = rec.sensors, []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for i in range(len(s["t_s"])):
            e = est.update(Sample(accelerometer=s["accelerometer"][i], gyro=s["gyro"][i],
                                  joint_pos=s["joint_pos"][i], joint_vel=s["joint_vel"][i],
                                  joint_effort=s["joint_effort"][i],
                                  contact=rec.planned_contact[i], dt_s=1e-3))  # fmt: skip
            out.append(e.corner_forces)
    pushed = np.any(rec.truth["push_force"] != 0, axis=1)
    err = np.array(out)[pushed] - rec.truth["corner_forces"][pushed]
    return float(np.sqrt(np.mean(err**2)))


def test_an_unknown_push_on_the_trunk_is_not_put_on_the_feet(pushed_stand):
    assert np.abs(pushed_stand.truth["push_force"]).max() == 300.0
    without = _corner_rmse_in_push(pushed_stand, 0.0)
    with_push = _corner_rmse_in_push(pushed_stand, 10.0)
    assert with_push < 0.6 * without, (with_push, without)
