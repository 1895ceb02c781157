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


"""
Heave from the buoy's vertical acceleration, its short-term prediction, and the compensation.

:class:`WaveModel` is the motion reference unit. A Kalman filter on a bank of lightly damped
oscillators spread over the swell's periods (the sea as a sum of narrow-band components,
each oscillator's process noise following the energy found in it, so the model's spectrum
becomes the sea's) and the accelerometer's bias. The IMU's specific force less gravity,
integrated over each sample interval, measures the change of the heave rate; the oscillators
integrate it once more to heave. What would make a double integrator drift, a constant or a
slow walk of the acceleration, no oscillator holds: the bias state takes it (integration with
the drift removed, without the phase error of a high-pass heave filter). The oscillators, run
forward without noise, predict the heave over the next seconds, and each one's wavenumber
(``omega^2 / g``, deep water) gives the wave's dynamic pressure at the payload's depth.

:class:`HeaveCompensator` turns that into what the depth loop needs. The payload's depth
below the mean surface is ``d = c - z`` (``c`` the cable geometry's depth, ``z`` the heave,
up), and its pressure reads ``m = d + sum_j z_j exp(-k_j d)`` (linear wave theory, see
:mod:`tether_mpc.core.sea`), so the loop controls ``c``: it is fed
``m + z - sum_j z_j exp(-k_j d)`` as its measurement and ``r + z(t + tau)`` as its setpoints,
and pays out as the buoy rises, reels in as it falls.
"""

from dataclasses import dataclass
import math

import numpy as np

from .sea import GRAVITY
from .settings import setting
from .settings import Settings
from .settings import SettingsError

# Damping of each oscillator of the wave model, as a share of its relative spacing to the
# next one (an offline sweep on the moderate and rough seas: 0.1 follows a swell between two
# oscillators best; 0.25 and more smear the spectrum and blunt the prediction).
DAMPING_PER_SPACING = 0.1
# Heave standard deviation the wave model expects a priori, m (its process noise: a swell of
# Hs 2 m); the measurements soon outweigh it.
PRIOR_HEAVE_STD = 0.5
# Time over which each oscillator's energy is averaged to set its process noise, s.
ADAPT_TIME = 20.0
# Least process noise of an oscillator, as a share of the most energetic one's.
ENERGY_FLOOR = 1.0e-3
# Random walk of the accelerometer bias the filter allows, m/s^2/sqrt(s) (a MEMS IMU's drift).
BIAS_WALK = 1.0e-4
# Fitted accelerations this far from gravity are no IMU's reading of a floating buoy, m/s^2.
MAX_SPECIFIC_FORCE = 50.0


@dataclass(frozen=True)
class HeaveSettings(Settings):
    """The heave estimator and the heave compensation of ``dmc`` mode."""

    heave_compensation: bool = setting(
        False, '', 'Compensate the buoy heave measured by buoy/imu (dmc mode): the winch pays '
        'out as the buoy rises, reels in as it falls')
    heave_min_period: float = setting(
        1.8, 's', 'Shortest wave period the heave model follows', low=0.5, high=30.0)
    heave_max_period: float = setting(
        12.0, 's', 'Longest wave period the heave model follows, about 1.7 x the peak period '
        '(longer: taken as IMU drift; longer still lets IMU noise in)',
        low=2.0, high=60.0)
    heave_oscillators: int = setting(
        60, '', 'Oscillators of the heave model, spread geometrically over its periods (more: '
        'finer, costs n^2 per IMU sample)', low=4, high=100)
    heave_accel_noise: float = setting(
        0.01, 'm/s^2', 'Expected white noise of the vertical acceleration (sets the filter '
        'gains)', low=1.0e-4, high=1.0)
    heave_warmup: float = setting(
        20.0, 's', 'IMU time the heave model needs before the compensation uses it',
        low=0.0, high=600.0)
    heave_prediction_time: float = setting(
        1.0, 's', 'How far ahead the heave prediction is taken whole; it fades to the mean '
        'surface over as long again after', low=0.0, high=10.0)
    imu_timeout: float = setting(
        0.5, 's', 'No buoy/imu for this long turns the compensation off until it returns',
        low=0.01, high=60.0)

    def check(self):
        if not self.heave_max_period > self.heave_min_period:
            raise SettingsError(
                f'heave_max_period ({self.heave_max_period:g} s) must exceed heave_min_period '
                f'({self.heave_min_period:g} s)')


class WaveModel:
    """
    The buoy's heave estimated online from its vertical specific force (see the module).

    A Kalman filter on a bank of lightly damped oscillators (periods geometrically spaced over
    ``heave_min_period .. heave_max_period``; heave the sum of their displacements), the
    accelerometer's bias (a random walk) and the heave rate at the last sample. Each pair of
    IMU samples gives the change of heave rate over their interval (the trapezoid rule of the
    acceleration less gravity and bias), which measures the oscillators' rates: the filter
    integrates twice, and what would make a double integrator drift, a constant or a slow
    walk of the acceleration, no oscillator can hold, so the bias state takes it.

    Parameters
    ----------
    settings : HeaveSettings

    """

    def __init__(self, settings):
        self.settings = settings
        count = settings.heave_oscillators
        self.omega = 2.0 * math.pi / np.geomspace(settings.heave_max_period,
                                                  settings.heave_min_period, count)
        ratio = (settings.heave_max_period / settings.heave_min_period) ** (1.0 / (count - 1))
        self.damping = min(0.5, DAMPING_PER_SPACING * (ratio - 1.0))
        self.wavenumber = self.omega ** 2 / GRAVITY
        size = 2 * count + 2
        # (heave m, rate m/s) per oscillator, the bias m/s^2, the heave rate at the last
        # sample m/s.
        self.state = np.zeros(size)
        variance = PRIOR_HEAVE_STD ** 2 / count
        # An oscillator driven by white noise of intensity q has a variance q / (4 zeta w^3).
        self._intensity = 4.0 * self.damping * self.omega ** 3 * variance
        self.covariance = np.zeros((size, size))
        for i, w in enumerate(self.omega):
            self.covariance[2 * i, 2 * i] = variance
            self.covariance[2 * i + 1, 2 * i + 1] = variance * w ** 2
        self.covariance[-2, -2] = 0.1 ** 2  # bias: up to 0.1 m/s^2 at the start
        self._noise = settings.heave_accel_noise ** 2
        self._last = None  # the last sample, m/s^2
        self._energy = np.full(count, variance)  # m^2, what each oscillator holds
        self.samples = 0
        self.elapsed = 0.0  # s of samples taken

    @property
    def ready(self):
        """Return whether the filter has seen ``heave_warmup`` of IMU."""
        return self.samples > 0 and self.elapsed >= self.settings.heave_warmup

    def _blocks(self, dt):
        """Return the oscillators' transition matrices over ``dt``, as four arrays."""
        w, zeta = self.omega, self.damping
        sigma = zeta * w
        wd = w * math.sqrt(1.0 - zeta ** 2)
        decay = np.exp(-sigma * dt)
        cos, sin = np.cos(wd * dt), np.sin(wd * dt)
        return (decay * (cos + sigma / wd * sin), decay * sin / wd,
                -decay * w ** 2 / wd * sin, decay * (cos - sigma / wd * sin))

    def _transition(self, matrix, dt_blocks):
        """Return the transition over one step applied to the rows of ``matrix``."""
        f11, f12, f21, f22 = dt_blocks
        x, v = matrix[0:-2:2], matrix[1:-2:2]
        out = np.empty_like(matrix)
        out[0:-2:2] = f11[:, None] * x + f12[:, None] * v
        out[1:-2:2] = f21[:, None] * x + f22[:, None] * v
        out[-2] = matrix[-2]
        out[-1] = v.sum(axis=0)  # remember the heave rate before the step
        return out

    def _predict(self, dt):
        # The transition is block diagonal (one 2 x 2 block per oscillator) but for the
        # remembered rate: applied to rows, then to columns, it costs O(n^2), not O(n^3).
        blocks = self._blocks(dt)
        self.state = self._transition(self.state[:, None], blocks)[:, 0]
        cov = self._transition(self._transition(self.covariance, blocks).T, blocks)
        # White acceleration noise over dt (the small-dt discretisation).
        q = self._intensity
        idx = np.arange(self.omega.size)
        cov[2 * idx, 2 * idx] += q * dt ** 3 / 3.0
        cov[2 * idx, 2 * idx + 1] += q * dt ** 2 / 2.0
        cov[2 * idx + 1, 2 * idx] += q * dt ** 2 / 2.0
        cov[2 * idx + 1, 2 * idx + 1] += q * dt
        cov[-2, -2] += BIAS_WALK ** 2 * dt
        self.covariance = cov

    def step(self, specific_force, dt):
        """
        Take one vertical specific-force sample (m/s^2, up, gravity in) ``dt`` s after the last.

        Raises
        ------
        ValueError
            If the sample is not finite or implausible, or ``dt`` is negative or not finite.

        """
        if not (math.isfinite(dt) and dt >= 0.0):
            raise ValueError(f'dt must be a non-negative number of seconds, got {dt!r}')
        if not (math.isfinite(specific_force)
                and abs(specific_force - GRAVITY) <= MAX_SPECIFIC_FORCE):
            raise ValueError(f'vertical specific force {specific_force!r:.40} m/s^2 is not '
                             'what a floating buoy feels')
        sample = float(specific_force) - GRAVITY
        if self._last is not None and dt > 0.0:
            self._predict(dt)
            self.elapsed += dt
            # The heave rate changed by the acceleration's integral: rates now less the rate
            # then, plus the bias's share.
            row = np.zeros(self.state.size)
            row[1:-2:2] = 1.0
            row[-2] = dt
            row[-1] = -1.0
            measured = 0.5 * (sample + self._last) * dt
            cov = self.covariance
            shared = cov @ row
            gain = shared / (row @ shared + 0.5 * self._noise * dt ** 2)
            self.state = self.state + gain * (measured - row @ self.state)
            cov = cov - np.outer(gain, shared)
            self.covariance = 0.5 * (cov + cov.T)
            self._adapt(dt)
        self._last = sample
        self.samples += 1

    def _adapt(self, dt):
        # Each oscillator's process noise follows the energy the filter finds in it (an
        # adaptive spectrum, as the swell's): a peaked sea is then modelled peaked, which
        # sharpens both the heave and its prediction.
        x, v = self.state[0:-2:2], self.state[1:-2:2]
        energy = x ** 2 + (v / self.omega) ** 2
        forget = math.exp(-dt / ADAPT_TIME)
        self._energy = forget * self._energy + (1.0 - forget) * energy
        floor = ENERGY_FLOOR * max(float(self._energy.max()), 1e-12)
        self._intensity = 2.0 * self.damping * self.omega ** 3 * np.maximum(self._energy, floor)

    def components(self, ahead=0.0):
        """
        Return each oscillator's heave ``ahead`` s from the last sample, m (up).

        Parameters
        ----------
        ahead : float or array_like
            Time ahead, s (not negative); an array gives one row per time.

        """
        ahead = np.asarray(ahead, dtype=float)[..., None]
        f11, f12, _, _ = self._blocks(ahead)
        return f11 * self.state[0:-2:2] + f12 * self.state[1:-2:2]

    def heave(self, ahead=0.0):
        """Return the heave ``ahead`` s from the last sample (array for an array), m, up."""
        value = self.components(ahead).sum(axis=-1)
        return float(value) if np.ndim(value) == 0 else value

    @property
    def heave_rate(self):
        """Return the heave rate at the last sample, m/s, up."""
        return float(np.sum(self.state[1:-2:2]))

    def dynamic_head(self, depth, ahead=0.0):
        """Return the wave's dynamic pressure head at ``depth`` (m, down), m, as estimated."""
        decay = np.exp(-self.wavenumber * max(float(depth), 0.0))
        return float(self.components(ahead) @ decay)

    @property
    def bias(self):
        """Return the estimated accelerometer bias, m/s^2."""
        return float(self.state[-2])


def prediction_weights(settings, times):
    """
    Return how much of the heave prediction is taken at ``times`` ahead (s), 0 .. 1.

    Whole up to ``heave_prediction_time``, then fading as a half cosine to nothing over as
    long again: a swell's phase is lost a few periods ahead, and the mean surface is then the
    best guess.
    """
    horizon = settings.heave_prediction_time
    times = np.asarray(times, dtype=float)
    if horizon == 0.0:
        return np.zeros_like(times)
    fade = np.clip((times - horizon) / horizon, 0.0, 1.0)
    return 0.5 * (1.0 + np.cos(math.pi * fade))


class HeaveCompensator:
    """
    The heave correction of the measured depth and of the setpoints (see the module).

    Parameters
    ----------
    settings : HeaveSettings
    period : float
        The control period, s (the setpoints' spacing).
    horizon : int
        Setpoints per preview (the prediction horizon).

    """

    def __init__(self, settings, period, horizon):
        self.settings = settings
        self.model = WaveModel(settings)
        self._ahead = period * np.arange(1, horizon + 1)
        self._weights = prediction_weights(settings, self._ahead)

    @property
    def ready(self):
        """Return whether the heave model is warm enough to compensate."""
        return self.model.ready

    def step(self, specific_force, dt):
        """Take one IMU sample (m/s^2, up, gravity in), ``dt`` s after the last."""
        self.model.step(specific_force, dt)

    def cable_depth(self, measured_depth, since=0.0):
        """
        Return the cable geometry's depth (m) from a pressure depth (m), ``since`` s after the IMU.

        ``m + z - sum_j z_j exp(-k_j m)``: the heave put back, the wave's dynamic head taken
        out (the measured depth stands for the true one in the decay; its error there is of
        the heave's size times ``k``, a few per cent).
        """
        return float(measured_depth + self.model.heave(since)
                     - self.model.dynamic_head(measured_depth, since))

    def reference(self, setpoints, since=0.0):
        """
        Return the cable-depth setpoints (m) for depth setpoints 1..N periods ahead (m).

        ``r(t + tau) + w(tau) z(t + tau)``: the depth below the mean surface is the cable
        depth less the heave, so the cable must ride the predicted heave; never less than 0
        (or than the setpoint, if that is above the surface): the cable cannot be shorter.
        """
        setpoints = np.asarray(setpoints, dtype=float)
        cable = setpoints + self._weights * self.model.heave(self._ahead + since)
        # No cable to reel in above the buoy: a payload to be at the surface stays there.
        return np.maximum(cable, np.minimum(setpoints, 0.0))
