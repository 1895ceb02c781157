# Copyright 2026 The tether_mpc authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.


"""The online gain estimator on the simulated plant: converges, bounded, frozen, robust."""

import math

import numpy as np
import pytest

from tether_mpc.core.gain_estimator import GainEstimator
from tether_mpc.core.gain_estimator import GainSettings
from tether_mpc.core.plant import PlantSettings
from tether_mpc.core.plant import WinchPlant
from tether_mpc.core.settings import SettingsError
from tether_mpc.core.settings import WinchLimits

PERIOD = 0.05
LIMITS = WinchLimits(max_pulse_rate=1500.0, max_pulse_accel=6000.0, depth_per_pulse=1e-4)
NOISE = 0.005  # m, the sensor's and the estimator's


def profile(seconds, amplitude=800.0, period=6.0):
    """Pulse rates, Hz: down and up again, as a cast does (sinusoid within the limits)."""
    t = PERIOD * np.arange(int(round(seconds / PERIOD)))
    return amplitude * np.sin(2.0 * math.pi * t / period)


def run(estimator, rates, plant_settings=None, frozen=False):
    """Drive the plant with ``rates`` and step ``estimator``; return the estimates, m/pulse."""
    settings = plant_settings or PlantSettings(gain=1e-4, noise_std=NOISE, seed=5,
                                               initial_depth=1.0)
    plant = WinchPlant(settings, LIMITS, PERIOD)
    estimator.reset(plant.measured_depth)
    estimates = []
    for rate in rates:
        measured = plant.step(rate, PERIOD)
        estimates.append(estimator.step(measured, plant.applied_rate, PERIOD, frozen=frozen))
    return np.array(estimates)


def estimator(initial_gain, **changes):
    return GainEstimator(GainSettings(**changes), initial_gain, NOISE, 4.0, 1.0)


@pytest.mark.parametrize('initial_gain', [0.5e-4, 1.25e-4, 2e-4])
def test_the_estimate_converges_to_the_true_gain_on_a_noisy_plant(initial_gain):
    estimates = run(estimator(initial_gain), profile(20.0))
    assert estimates[-1] == pytest.approx(1e-4, rel=0.02)
    # It gets most of the way within the first down-and-up.
    assert abs(estimates[int(6.0 / PERIOD)] - 1e-4) < 0.1 * abs(initial_gain - 1e-4) + 2e-6


def test_the_estimate_stays_within_its_bounds():
    far = PlantSettings(gain=1e-3, noise_std=NOISE, seed=5, initial_depth=1.0)
    high = run(estimator(1e-4), profile(20.0, amplitude=100.0), far)
    assert high.max() <= 4.0 * 1e-4 * (1.0 + 1e-12) and high[-1] == pytest.approx(4e-4)
    low = run(estimator(1e-4, gain_min_ratio=0.5), profile(20.0),
              PlantSettings(gain=1e-5, noise_std=NOISE, seed=5, initial_depth=1.0))
    assert low.min() >= 0.5e-4 * (1.0 - 1e-12) and low[-1] == pytest.approx(0.5e-4)


def test_the_estimate_is_frozen_while_the_motor_is_still_slow_or_held():
    # Still: noise alone, however long, teaches nothing.
    still = estimator(2e-4)
    assert np.all(run(still, np.zeros(400)) == 2e-4) and still.frozen
    # Slow: below gain_min_rate.
    slow = estimator(2e-4, gain_min_rate=50.0)
    assert np.all(run(slow, np.full(400, 40.0)) == 2e-4)
    # Held by the safety layer: the caller says so, whatever the rate.
    held = estimator(2e-4)
    assert np.all(run(held, profile(10.0), frozen=True) == 2e-4) and held.frozen
    # Off: the same, and the same run learns when it is on.
    assert np.all(run(estimator(2e-4, gain_estimation=False), profile(10.0)) == 2e-4)
    assert run(estimator(2e-4), profile(10.0))[-1] == pytest.approx(1e-4, rel=0.05)


def test_what_was_learned_survives_a_hold():
    gains = estimator(2e-4)
    learned = run(gains, profile(12.0))[-1]
    after = run(gains, np.concatenate([np.zeros(600), profile(3.0, amplitude=300.0)]))
    assert abs(after[-1] - 1e-4) <= abs(learned - 1e-4) + 0.02e-4


@pytest.mark.parametrize('offset', [0.05, -0.05, 0.1])
def test_a_sudden_displacement_does_not_wreck_the_estimate(offset):
    # The payload pulled up (or let drop) while the winch turns, then let go.
    displaced = PlantSettings(gain=1e-4, noise_std=NOISE, seed=5, initial_depth=1.0,
                              displacement_times=[2.0, 8.0], displacement_offsets=[offset] * 2,
                              displacement_durations=[1.5, 1.5])
    gains = estimator(1e-4)
    estimates = run(gains, profile(12.0), displaced)
    undisturbed = run(estimator(1e-4), profile(12.0))
    assert gains.jumps >= 4  # both pulls, both releases
    after = slice(int(2.0 / PERIOD), None)
    assert np.max(np.abs(estimates[after] - undisturbed[after])) < 0.04e-4
    assert np.max(np.abs(estimates[after] - 1e-4)) < 0.05e-4
    # Without the jump test the same pulls do wreck it: the test above can fail.
    blind = GainEstimator(GainSettings(), 1e-4, NOISE, 0.0, 1.0)
    assert np.max(np.abs(run(blind, profile(12.0), displaced)[after] - 1e-4)) > 0.1e-4


def test_a_known_delay_of_the_depth_is_allowed_for():
    # A sensor that reads 0.2 s late: without the delay the first seconds of a move look like a
    # smaller gain; with it the estimate is as on a prompt sensor.
    late = PlantSettings(gain=1e-4, noise_std=NOISE, seed=5, initial_depth=1.0,
                         sensor_delay=0.2)
    rates = profile(12.0, period=3.0)
    blind = run(estimator(1e-4), rates, late)
    told = run(estimator(1e-4, gain_delay=0.2), rates, late)
    later = slice(int(4.0 / PERIOD), None)
    assert np.mean(np.abs(told[later] - 1e-4)) < 0.5 * np.mean(np.abs(blind[later] - 1e-4))
    assert told[-1] == pytest.approx(1e-4, rel=0.03)


def test_the_loop_adds_the_lag_and_delay_its_model_has():
    # dmc mode's model lag, payout lag and dead time are lags of the depth behind the pulses:
    # the estimate allows for them as for gain_delay.
    from tether_mpc.core.dmc import DmcSettings
    settings = DmcSettings(model_lag=0.05, model_payout_lag=0.1, model_delay=0.06)
    made = GainEstimator.from_settings(GainSettings(), 1e-4, settings)
    assert made.model_lag == pytest.approx(0.21)
    late = PlantSettings(gain=1e-4, noise_std=NOISE, seed=5, initial_depth=1.0,
                         sensor_delay=0.06, lag=0.15)
    rates = profile(12.0, period=3.0)
    told = run(made, rates, late)
    blind = run(GainEstimator.from_settings(GainSettings(), 1e-4, DmcSettings()), rates, late)
    later = slice(int(4.0 / PERIOD), None)
    assert np.mean(np.abs(told[later] - 1e-4)) < 0.5 * np.mean(np.abs(blind[later] - 1e-4))


def test_settings_refuse_bad_values_with_a_clear_message():
    with pytest.raises(SettingsError, match='gain_min_ratio .* must be below gain_max_ratio'):
        GainSettings(gain_min_ratio=1.0, gain_max_ratio=1.0)
    with pytest.raises(SettingsError, match='gain_drift: 0.0 1/sqrt.s. is below the minimum'):
        GainSettings(gain_drift=0.0)
    with pytest.raises(ValueError, match='initial gain must be a positive number'):
        GainEstimator(GainSettings(), 0.0, NOISE, 4.0)
    with pytest.raises(ValueError, match='dt must be a positive number'):
        estimator(1e-4).step(1.0, 0.0, 0.0)


def test_retuned_bounds_take_the_estimate_inside_them():
    gains = estimator(1e-4)
    run(gains, profile(12.0), PlantSettings(gain=3e-4, noise_std=NOISE, seed=5,
                                            initial_depth=1.0))
    assert gains.gain > 2.5e-4
    gains.retune(GainSettings(gain_max_ratio=2.0))
    assert gains.gain == pytest.approx(2e-4) and gains.ratio == pytest.approx(2.0)
