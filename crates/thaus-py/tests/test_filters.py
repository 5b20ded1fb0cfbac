"""The filters: the diver KF against filterpy's KalmanFilter, the robot EKF's gate."""

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

import thaus


def test_diver_kf_equals_filterpy():
    rng = np.random.default_rng(11)
    mean = np.array([1.0, -2.0, 0.3, 0.1])
    cov = np.diag([0.5, 0.5, 0.2, 0.2]) ** 2
    ours = thaus.DiverKf(mean, cov, dt=0.25)
    ref = KalmanFilter(dim_x=4, dim_z=2)
    ref.x = mean.copy()
    ref.P = cov.copy()
    ref.F, ref.Q, ref.H, ref.R = ours.F, ours.Q, ours.H, ours.R
    assert ours.F.shape == (4, 4) and ours.H.shape == (2, 4)
    truth = mean.copy()
    for k in range(200):
        ours.predict()
        ref.predict()
        truth = ours.F @ truth
        if k % 7 != 3:  # some steps without a measurement
            y = truth[:2] + rng.normal(scale=0.1, size=2)
            assert ours.update(y) == "accepted"
            ref.update(y)
        np.testing.assert_allclose(ours.mean, ref.x.ravel(), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(ours.cov, ref.P, rtol=1e-12, atol=1e-12)


def test_robot_ekf_gates_an_outlier():
    cov = np.diag([0.1, 0.1, 0.05, 0.05, 0.05, 0.01]) ** 2
    ekf = thaus.RobotEkf(np.zeros(6), cov)
    ekf.predict([10.0, 0.0, 0.0])
    assert ekf.mean[3] > 0  # surging forward
    before = ekf.mean.copy()
    assert ekf.update([50.0, 0.0, 0.0]) == "gated"
    np.testing.assert_array_equal(ekf.mean, before)
    assert ekf.update([before[0] + 0.01, 0.0, 0.0]) == "accepted"
    assert ekf.nis is not None and ekf.nis < ekf.gate_threshold
    assert np.all(np.linalg.eigvalsh(ekf.cov) > 0)


def test_filter_arguments():
    with pytest.raises(ValueError, match="cov"):
        thaus.DiverKf(np.zeros(4), -np.eye(4))
    with pytest.raises(ValueError, match="shape"):
        thaus.DiverKf(np.zeros(3), np.eye(4))
    with pytest.raises(ValueError, match="dt"):
        thaus.DiverKf(np.zeros(4), np.eye(4), dt=-1.0)
    with pytest.raises(ValueError, match="gate_probability"):
        thaus.RobotEkf(np.zeros(6), np.eye(6), gate_probability=2.0)
    kf = thaus.DiverKf(np.zeros(4), np.eye(4))
    assert kf.update([np.nan, 0.0]) == "non_finite"
