"""The convergence figure against the statistics of a running mean."""

import numpy as np

from engine.lab.convergence import ConvergenceTracker, relative_change


class MeanOfNoise:
    """An accumulator stand-in: every pixel extracted in every trial, values mu + N(0, sigma)."""

    def __init__(self, shape, mu, sigma, seed=0):
        self.rng, self.mu, self.sigma = np.random.default_rng(seed), mu, sigma
        self.sum = np.zeros((1, *shape))
        self.trial_count = 0
        self.n1 = np.zeros(shape, np.int32)

    def add(self):
        self.sum += self.mu + self.sigma * self.rng.standard_normal(self.sum.shape)
        self.trial_count += 1
        self.n1 += 1

    def extracted_mean(self):
        return self.sum / np.maximum(self.n1, 1)


def test_change_of_a_running_mean_falls_as_one_over_n():
    # E_n - E_{n-1} = (x_n - E_{n-1}) / n has variance sigma^2 (1 + 1/(n-1)) / n^2.
    mu, sigma = 100.0, 10.0
    acc, tracker = MeanOfNoise((400, 400), mu, sigma), ConvergenceTracker(0)
    points = []
    for _ in range(12):
        acc.add()
        points.append(tracker.update(acc))
    assert points[0] == (1, 1.0)
    for n, change in points[1:]:
        predicted = sigma * np.sqrt(1 + 1 / (n - 1)) / n / mu
        # sampling statistics: the rms change over 160 000 pixels has a relative standard error
        # of 1 / sqrt(2 x 160 000) = 0.18 %: 3 % is 17 of them
        assert abs(change / predicted - 1) < 0.03, (n, change, predicted)


def test_relative_change_without_pixels_is_nan():
    a = np.ones((3, 3))
    assert np.isnan(relative_change(a, a, np.zeros((3, 3), bool)))
    assert relative_change(a, 2 * a, np.ones((3, 3), bool)) == 0.5
