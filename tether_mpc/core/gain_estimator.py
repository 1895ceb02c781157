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
Online estimate of the plant's depth per pulse, from what the pulses did to the depth.

The winch integrates: over one period the payload moves ``g n`` metres for ``n`` pulses, ``g``
the depth per pulse. :class:`GainEstimator` is a two-state Kalman filter of depth and ``g``
(linear, since the pulses are known), so it is the least-squares fit of the measured depth to
the counted pulses, with an unknown start depth, over a memory set by how fast ``g`` may
drift. What keeps it sane on a real winch:

- bounded: ``g`` stays within ``gain_min_ratio .. gain_max_ratio`` of the starting value (what
  ``identify`` measured, the configured model gain);
- robust to noise: the measurement noise is the DMC estimator's ``noise_std``, and an
  innovation beyond two standard deviations counts with a Huber weight;
- robust to sudden displacements: an innovation beyond ``jump_sigmas`` noise standard
  deviations is a displaced payload, not a gain: the depth is taken whole, ``g`` left alone;
- frozen while the motor is still or slow (below ``gain_min_rate``: too few pulses to learn
  from, and a stalled drum says nothing of the gain) or held by the safety layer (the caller
  says so): the depth is still followed, ``g`` and its uncertainty do not change.

Pulse rates are Hz, positive paying out (down); depths m, positive down.
"""

from dataclasses import dataclass
import math

import numpy as np

from .settings import setting
from .settings import Settings
from .settings import SettingsError

# Innovations beyond this many standard deviations count with a Huber weight (less than
# whole), so one outlier the jump test misses moves the gain by a bounded amount.
HUBER_SIGMAS = 2.0
# Random walk of the depth, as a fraction of the noise variance per sample: room for a slow
# unmodelled drift (a settling current) without blaming it all on the gain.
DEPTH_WALK = 0.02
# Longest lag of the depth behind the pulses the estimator models, s: a delay set this much
# too long still leaves the loop within 4x its tracking error (the sweep in test_dmc.py).
MAX_DELAY = 0.2


@dataclass(frozen=True)
class GainSettings(Settings):
    """Online estimation of the plant's depth per pulse (``dmc`` mode)."""

    gain_estimation: bool = setting(
        True, '', 'Learn the depth per pulse online from what the pulses did to the depth '
        '(dmc mode); false keeps the model gain fixed', runtime=True)
    gain_min_ratio: float = setting(
        0.25, '', 'Lowest estimate of the depth per pulse, as a fraction of the model gain it '
        'starts from', low=0.05, high=1.0, runtime=True)
    gain_max_ratio: float = setting(
        4.0, '', 'Highest estimate of the depth per pulse, as a multiple of the model gain it '
        'starts from', low=1.0, high=20.0, runtime=True)
    gain_prior: float = setting(
        0.25, '', 'How far the starting model gain may be off, as a fraction of it (the '
        "estimate's standard deviation before it has learned anything): larger learns a badly "
        'identified gain faster, smaller follows less of the noise of the first readings of a '
        'cast', low=0.01, high=2.0)
    gain_drift: float = setting(
        0.02, '1/sqrt(s)', 'How fast the true depth per pulse may wander while the winch turns '
        '(drum layers, cable angle), as a fraction of it per square root of a second of '
        'motion; larger follows faster and forgets sooner', low=1.0e-4, high=1.0, runtime=True)
    gain_min_rate: float = setting(
        50.0, 'Hz', 'Below this pulse rate the estimate is frozen: too few pulses to learn from',
        low=1.0, high=20000.0, runtime=True)
    gain_delay: float = setting(
        0.0, 's', "How long the measured depth lags the pulses: the sensor's delay plus the "
        "payout's lag behind the pulse rate, beyond what the model has (model_lag, "
        'model_payout_lag and model_delay are added); the estimate compares each depth with '
        'the pulses this long before it', low=0.0,
        high=MAX_DELAY, runtime=True)

    def check(self):
        if self.gain_min_ratio >= self.gain_max_ratio:
            raise SettingsError(
                f'gain_min_ratio ({self.gain_min_ratio:g}) must be below gain_max_ratio '
                f'({self.gain_max_ratio:g})')


class GainEstimator:
    """
    Kalman filter of depth and depth per pulse, stepped once per sample.

    Parameters
    ----------
    settings : GainSettings
        Bounds, drift and freezing threshold.
    initial_gain : float
        Depth per pulse to start from, m (the identified model gain); the bounds are relative
        to it.
    noise_std : float
        Depth measurement noise, m (one standard deviation).
    jump_sigmas : float
        An innovation beyond this many ``noise_std`` is a displacement, not a gain; 0 never.
    initial_depth : float, optional
        Depth at the start, m.

    """

    def __init__(self, settings, initial_gain, noise_std, jump_sigmas, initial_depth=0.0,
                 model_lag=0.0):
        if not (math.isfinite(initial_gain) and initial_gain > 0.0):
            raise ValueError(f'initial gain must be a positive number of m per pulse, got '
                             f'{initial_gain!r}')
        if not (math.isfinite(noise_std) and noise_std > 0.0):
            raise ValueError(f'noise_std must be a positive number of m, got {noise_std!r}')
        self.initial_gain = float(initial_gain)
        self.noise_var = float(noise_std) ** 2
        self.jump = jump_sigmas * float(noise_std) if jump_sigmas > 0.0 else math.inf
        self.gain = self.initial_gain
        self._prior_var = (settings.gain_prior * self.initial_gain) ** 2
        self._gain_var = self._prior_var
        self.frozen = True
        self.jumps = 0        # displacements seen (innovations taken whole)
        self.model_lag = float(model_lag)
        self._rates = []      # pulse rates (Hz) and their durations (s), newest last
        self.retune(settings)
        self.reset(initial_depth)

    @classmethod
    def from_settings(cls, settings, initial_gain, dmc_settings, initial_depth=0.0):
        """Make the estimator with the DMC estimator's noise figure, jump test, lag and delay."""
        return cls(settings, initial_gain, dmc_settings.noise_std, dmc_settings.jump_sigmas,
                   initial_depth, dmc_settings.model_lag + dmc_settings.model_payout_lag
                   + dmc_settings.model_delay)

    def retune(self, settings):
        """Take new settings while running; the estimate is brought inside new bounds."""
        self.settings = settings
        self.gain = float(np.clip(self.gain, *self.bounds))

    @property
    def bounds(self):
        """Return the lowest and highest estimate allowed, m per pulse."""
        s = self.settings
        return s.gain_min_ratio * self.initial_gain, s.gain_max_ratio * self.initial_gain

    @property
    def ratio(self):
        """Return the estimate over the starting gain."""
        return self.gain / self.initial_gain

    @property
    def gain_std(self):
        """Return the standard deviation of the estimate, m/pulse (the filter's own figure)."""
        return math.sqrt(self._gain_var)

    def reset(self, depth):
        """Start following the depth again from ``depth`` (m), keeping what was learned."""
        self.depth = float(depth)
        self._depth_var = self.noise_var
        self._cross = 0.0  # covariance of the depth and gain errors, m^2/pulse

    def _delayed_rate(self, rate, dt):
        """Record ``rate`` over ``dt``; return the mean rate over the ``dt`` ending a delay ago."""
        self._rates.append((float(rate), dt))
        delay = min(self.settings.gain_delay + self.model_lag, MAX_DELAY)
        # Drop what lies wholly beyond the delay and the sample before it.
        kept, total = 0, 0.0
        for _, length in reversed(self._rates):
            kept += 1
            total += length
            if total >= delay + dt:
                break
        del self._rates[:-kept]
        if delay <= 0.0:
            return float(rate)
        # Average the recorded rates over [now - delay - dt, now - delay]; before the record
        # began the winch stood still.
        pulses, end = 0.0, 0.0  # end: how far back the current entry ends, s
        for value, length in reversed(self._rates):
            start = end + length
            overlap = min(start, delay + dt) - max(end, delay)
            if overlap > 0.0:
                pulses += value * overlap
            end = start
        return pulses / dt

    def step(self, measured_depth, applied_pulse_rate, dt, frozen=False):
        """
        Advance one sample and correct with the depth measured at its end.

        Parameters
        ----------
        measured_depth : float
            Depth measured now, m (positive down).
        applied_pulse_rate : float
            Pulse rate the winch ran at since the last sample, Hz (positive paying out).
        dt : float
            Time passed, s.
        frozen : bool, optional
            True when the safety layer held or stopped the motor over the sample: the pulses
            say nothing of the gain then.

        Returns
        -------
        float
            The estimated depth per pulse, m.

        """
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f'dt must be a positive number of seconds, got {dt!r}')
        # The depth measured now shows the pulses of a delay ago.
        rate = self._delayed_rate(0.0 if frozen else applied_pulse_rate, dt)
        pulses = rate * dt
        slowest = min(abs(rate), abs(applied_pulse_rate))
        self.frozen = (frozen or not self.settings.gain_estimation
                       or slowest < self.settings.gain_min_rate)
        # Predict: the depth moves by the pulses at the estimated gain; the gain's uncertainty
        # grows with time in motion only, so a long hold does not forget what was learned.
        self.depth += self.gain * pulses
        if self.frozen:
            self._depth_var += self.noise_var * DEPTH_WALK
            self._cross = 0.0
        else:
            self._depth_var += (2.0 * pulses * self._cross + pulses ** 2 * self._gain_var
                                + self.noise_var * DEPTH_WALK)
            self._cross += pulses * self._gain_var
            walk = (self.settings.gain_drift * self.initial_gain) ** 2 * dt
            self._gain_var = min(self._gain_var + walk, self._prior_var)
        innovation = float(measured_depth) - self.depth
        if abs(innovation) > self.jump:
            # A displaced (or released) payload: take the depth whole, learn nothing from it.
            self.jumps += 1
            self.reset(measured_depth)
            return self.gain
        spread = self._depth_var + self.noise_var
        limit = HUBER_SIGMAS * math.sqrt(spread)
        if abs(innovation) > limit:
            spread *= abs(innovation) / limit  # Huber: the update grows only linearly
        depth_gain, gain_gain = self._depth_var / spread, self._cross / spread
        self.depth += depth_gain * innovation
        depth_var, cross = self._depth_var, self._cross
        self._depth_var = depth_var * (1.0 - depth_gain)
        self._cross = cross * (1.0 - depth_gain)
        if not self.frozen:
            self._gain_var = max(self._gain_var - gain_gain * cross, 1e-6 * self._prior_var)
            low, high = self.bounds
            gain = self.gain + gain_gain * innovation
            if not low <= gain <= high:
                gain = min(max(gain, low), high)
                self._cross = 0.0  # at a bound: the depth no longer tells the gain apart
            self.gain = gain
        return self.gain
