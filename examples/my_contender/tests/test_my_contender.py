import numpy as np

from fdd_ftc.contenders import EstimationProblem, check_contender
from my_contender import make


def test_recovers_a_known_ramp():
    Te = 1e-3
    t = np.arange(50) * Te
    theta = np.stack([0.3 * t, -0.2 * t], -1)[None]  # constant velocities 0.3, -0.2 rad/s
    problem = EstimationProblem(u=np.zeros((1, 50, 2)), y=theta, t=t, Te=Te)
    x = check_contender(make()).estimate(problem)
    assert x.shape == (1, 50, 4)
    np.testing.assert_allclose(x[0, 1:, :2], theta[0, 1:])
    np.testing.assert_allclose(x[0, 2:, 2:], np.broadcast_to([0.3, -0.2], (48, 2)), rtol=1e-9)
