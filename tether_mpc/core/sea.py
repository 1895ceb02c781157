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
The sea state: a seeded JONSWAP swell that heaves the buoy, its pressure below, and a buoy IMU.

The buoy is taken as a wave follower (small beside the waves), so its heave ``z`` (m, REP-103
positive up) is the sea surface elevation ``eta`` above the mean level at the buoy:

    eta(t) = sum_i a_i cos(omega_i t + phi_i)

with ``a_i = sqrt(2 S(omega_i) d_omega_i)`` from the JONSWAP spectrum (DNV-RP-C205, 3.5.5):

    S(omega) = A_gamma (5 / 16) Hs^2 omega_p^4 omega^-5 exp(-5/4 (omega / omega_p)^-4)
               gamma^exp(-(omega - omega_p)^2 / (2 sigma^2 omega_p^2))

(``A_gamma = 1 - 0.287 ln gamma``; ``sigma`` 0.07 below the peak, 0.09 above) and uniform
random phases. The frequencies are jittered at random inside equal bins, so the record never
repeats; the amplitudes are scaled so that ``4 sqrt(sum a_i^2 / 2)`` is exactly ``Hs``.

Below the surface, deep-water linear wave theory (Dean & Dalrymple, "Water Wave Mechanics for
Engineers and Scientists", 1991, Sec. 4.4) gives the pressure head at a depth ``d`` (m, down)
below the mean surface as the hydrostatic ``d`` plus the wave's dynamic part, which decays
with depth per component (``k_i = omega_i^2 / g``, the deep-water dispersion relation):

    p / (rho g) = d + sum_i a_i cos(omega_i t + phi_i) exp(-k_i d)

so a sensor carried with the buoy at a fixed cable length sees only the part
``1 - exp(-k d)`` of the heave that moves it through the water column. Above the mean level
(under a crest) the head is hydrostatic below the surface, ``d + eta``.
"""

from dataclasses import dataclass
import math

import numpy as np

from .settings import setting
from .settings import Settings
from .settings import SettingsError

GRAVITY = 9.80665  # m/s^2, standard gravity (the IMU's specific force at rest)
# The band of the swell's components, in multiples of the peak frequency: below 0.5 the
# spectrum holds ~1e-9 of the energy; above 3 the short waves hold ~1 % of it and are too
# short to heave a buoy of a metre or so.
BAND = (0.5, 3.0)
# Shortest IMU period, s (a 200 Hz IMU).
MIN_IMU_PERIOD = 0.005


@dataclass(frozen=True)
class SeaSettings(Settings):
    """The swell that heaves the buoy (off when ``wave_height`` is 0)."""

    wave_height: float = setting(
        0.0, 'm', 'Significant wave height Hs of the swell (4 x the heave std); 0: calm water, '
        'no heave', low=0.0, high=20.0)
    wave_period: float = setting(6.0, 's', 'Peak period Tp of the JONSWAP spectrum', low=2.0,
                                 high=25.0)
    wave_peak_enhancement: float = setting(
        3.3, '', 'JONSWAP peak-enhancement factor gamma (1: Pierson-Moskowitz)', low=1.0,
        high=7.0)
    wave_components: int = setting(
        200, '', 'Random-phase components of the swell (more: a longer record before it looks '
                 'periodic)', low=10, high=2000)
    wave_seed: int = setting(1, '', 'Seed of the swell (frequencies and phases)', low=0,
                             high=2 ** 31 - 1)


@dataclass(frozen=True)
class ImuSettings(Settings):
    """The buoy's IMU as simulated: its vertical specific force, noise and drifting bias."""

    imu_period: float = setting(
        0.0, 's', 'Period of the simulated buoy IMU (buoy/imu); 0: no IMU. Else at least '
        f'{MIN_IMU_PERIOD:g} s', low=0.0, high=1.0)
    imu_noise_std: float = setting(
        0.005, 'm/s^2', 'White noise on each vertical acceleration sample', low=0.0, high=1.0)
    imu_bias: float = setting(0.02, 'm/s^2', 'Accelerometer bias at the start', low=-1.0,
                              high=1.0)
    imu_bias_walk: float = setting(
        1.0e-5, 'm/s^2/sqrt(s)', 'Random walk of the bias (its slow drift; a MEMS IMU of '
        'navigation grade)', low=0.0, high=0.01)
    imu_seed: int = setting(2, '', 'Seed of the IMU noise and bias drift', low=0,
                            high=2 ** 31 - 1)

    def check(self):
        if 0.0 < self.imu_period < MIN_IMU_PERIOD:
            raise SettingsError(f'imu_period ({self.imu_period:g} s) must be 0 (no IMU) or at '
                                f'least {MIN_IMU_PERIOD:g} s')


def jonswap(omega, wave_height, peak_period, gamma=3.3):
    """
    Return the JONSWAP spectral density at ``omega`` (rad/s), m^2 s/rad (DNV-RP-C205 3.5.5).

    Parameters
    ----------
    omega : array_like
        Angular frequencies, rad/s (positive).
    wave_height : float
        Significant wave height Hs, m.
    peak_period : float
        Peak period Tp, s.
    gamma : float, optional
        Peak-enhancement factor.

    """
    omega = np.asarray(omega, dtype=float)
    peak = 2.0 * math.pi / peak_period
    sigma = np.where(omega <= peak, 0.07, 0.09)
    pierson_moskowitz = (5.0 / 16.0) * wave_height ** 2 * peak ** 4 * omega ** -5.0 \
        * np.exp(-1.25 * (omega / peak) ** -4.0)
    shape = gamma ** np.exp(-0.5 * ((omega - peak) / (sigma * peak)) ** 2)
    return (1.0 - 0.287 * math.log(gamma)) * pierson_moskowitz * shape


class Sea:
    """
    A seeded realisation of :class:`SeaSettings`: heave, its rate and acceleration, pressure.

    Every method takes the time ``t`` in seconds (any real number: the sea is there before a
    cast starts) and is deterministic.
    """

    def __init__(self, settings):
        self.settings = settings
        rng = np.random.default_rng(settings.wave_seed)
        count = settings.wave_components if settings.wave_height > 0.0 else 0
        peak = 2.0 * math.pi / settings.wave_period
        edges = np.linspace(BAND[0] * peak, BAND[1] * peak, count + 1)
        width = np.diff(edges)
        self.omega = edges[:-1] + width * rng.uniform(size=count)
        self.phase = rng.uniform(0.0, 2.0 * math.pi, size=count)
        amplitude = np.sqrt(2.0 * jonswap(self.omega, settings.wave_height,
                                          settings.wave_period,
                                          settings.wave_peak_enhancement) * width)
        if count:
            # Hs = 4 sqrt(m0): the band's variance made exactly (Hs / 4)^2.
            amplitude *= (settings.wave_height / 4.0) / math.sqrt(0.5 * np.sum(amplitude ** 2))
        self.amplitude = amplitude
        self.wavenumber = self.omega ** 2 / GRAVITY  # deep water, rad/m

    @property
    def calm(self):
        """Return whether there are no waves."""
        return self.omega.size == 0

    def _angle(self, t):
        return self.omega * float(t) + self.phase

    def heave(self, t):
        """Return the heave of the buoy (the surface elevation) at ``t``, m, positive up."""
        return float(self.amplitude @ np.cos(self._angle(t)))

    def heave_rate(self, t):
        """Return the buoy's vertical velocity at ``t``, m/s, positive up."""
        return float(-(self.amplitude * self.omega) @ np.sin(self._angle(t)))

    def heave_acceleration(self, t):
        """Return the buoy's vertical acceleration at ``t``, m/s^2, positive up."""
        return float(-(self.amplitude * self.omega ** 2) @ np.cos(self._angle(t)))

    def dynamic_head(self, t, depth):
        """
        Return the wave's dynamic pressure head at ``depth`` (m below the mean surface), m.

        ``sum_i a_i cos(omega_i t + phi_i) exp(-k_i max(depth, 0))``: the pressure a wave adds
        to the hydrostatic, over ``rho g``.
        """
        decay = np.exp(-self.wavenumber * max(float(depth), 0.0))
        return float((self.amplitude * decay) @ np.cos(self._angle(t)))

    def pressure_head(self, t, depth):
        """Return the pressure head at ``depth`` (m below the mean surface) at ``t``, m."""
        return float(depth) + self.dynamic_head(t, depth)


class BuoyImu:
    """
    The buoy IMU's vertical specific force, as an accelerometer reports it (REP-145).

    ``a_z + g + bias + noise`` in m/s^2, z up (an IMU at rest reads +g); the bias starts at
    ``imu_bias`` and walks by ``imu_bias_walk`` per square-root second.

    Parameters
    ----------
    settings : ImuSettings
    sea : Sea
        The swell that moves the buoy.

    """

    def __init__(self, settings, sea):
        self.settings = settings
        self.sea = sea
        self.bias = settings.imu_bias
        self._rng = np.random.default_rng(settings.imu_seed)

    def read(self, t, dt):
        """
        Return the vertical specific force at ``t`` (s), m/s^2, ``dt`` s after the last read.

        Raises
        ------
        ValueError
            If ``dt`` is negative or not finite.

        """
        if not (math.isfinite(dt) and dt >= 0.0):
            raise ValueError(f'dt must be a non-negative number of seconds, got {dt!r}')
        s = self.settings
        if s.imu_bias_walk > 0.0 and dt > 0.0:
            self.bias += self._rng.normal(0.0, s.imu_bias_walk * math.sqrt(dt))
        noise = self._rng.normal(0.0, s.imu_noise_std) if s.imu_noise_std > 0.0 else 0.0
        return self.sea.heave_acceleration(t) + GRAVITY + self.bias + noise
