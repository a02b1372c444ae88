"""The applied acceleration from noisy speed: a constant-acceleration Kalman filter.

The lab measures speed, not the pedal's effect. With state [v, a] and a random-walk
acceleration (white jerk), filterpy's :class:`~filterpy.kalman.KalmanFilter` gives the
causal estimate a live session uses; the Rauch-Tung-Striebel smoother gives the better,
non-causal estimate for offline fits. The applied control is then
``u^f = a + k_d v^2 + mu g`` (Eq. 1), see :func:`applied_control`.
"""

import numpy as np

from sim.params import VehicleParams
from sim.vehicle import resistance_mps2


def _filter(step_s: float, speed_noise_mps: float, jerk_mps3: float, initial_speed_mps: float):
    """The filter, with filterpy imported only now: it pulls in scipy.stats (a second of every
    session's start-up), and only a session with a noisy speed sensor needs it."""
    from filterpy.common import Q_discrete_white_noise
    from filterpy.kalman import KalmanFilter

    kf = KalmanFilter(dim_x=2, dim_z=1)
    kf.F = np.array([[1.0, step_s], [0.0, 1.0]])
    kf.H = np.array([[1.0, 0.0]])
    kf.R *= speed_noise_mps ** 2
    kf.Q = Q_discrete_white_noise(dim=2, dt=step_s, var=jerk_mps3 ** 2)
    kf.x = np.array([[initial_speed_mps], [0.0]])
    kf.P = np.diag([speed_noise_mps ** 2, 1.0])
    return kf


class AccelerationFilter:
    """Causal estimate of speed and net acceleration from speed samples.

    Parameters
    ----------
    step_s : float
        Sample period (a frame in the lab).
    speed_noise_mps : float
        Standard deviation of the speed measurement.
    jerk_mps3 : float
        Standard deviation of the jerk the model allows.
    initial_speed_mps : float
    """

    def __init__(self, step_s: float, speed_noise_mps: float = 0.05, jerk_mps3: float = 3.0,
                 initial_speed_mps: float = 0.0):
        self._kf = _filter(step_s, speed_noise_mps, jerk_mps3, initial_speed_mps)

    def update(self, speed_mps: float) -> tuple[float, float]:
        """Take one speed sample; returns the estimated (speed, net acceleration)."""
        self._kf.predict()
        self._kf.update(np.array([[speed_mps]]))
        return float(self._kf.x[0, 0]), float(self._kf.x[1, 0])


def smoothed_acceleration(speeds_mps: np.ndarray, step_s: float, speed_noise_mps: float = 0.05,
                          jerk_mps3: float = 3.0) -> tuple[np.ndarray, np.ndarray]:
    """RTS-smoothed (speed, net acceleration) of a whole recording."""
    speeds = np.asarray(speeds_mps, dtype=float)
    kf = _filter(step_s, speed_noise_mps, jerk_mps3, float(speeds[0]) if speeds.size else 0.0)
    means, covariances, _, _ = kf.batch_filter(speeds.reshape(-1, 1))
    smoothed, _, _, _ = kf.rts_smoother(means, covariances)
    return smoothed[:, 0, 0], smoothed[:, 1, 0]


def applied_control(speed_mps, net_acceleration_mps2, vehicle: VehicleParams):
    """The applied control u^f that produced a net acceleration at a speed (Eq. 1 inverted)."""
    return net_acceleration_mps2 + resistance_mps2(speed_mps, vehicle)
