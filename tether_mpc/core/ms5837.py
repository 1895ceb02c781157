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
MS5837-30BA pressure sensor: raw readings to pressure and temperature, pressure to depth.

The conversion follows the TE Connectivity MS5837-30BA datasheet: first-order compensation
from the factory PROM coefficients C1..C6 and the raw pressure (D1) and temperature (D2)
conversions, then the second-order (low/high temperature) correction. The PROM carries a
CRC-4 in the top nibble of word 0, checked before any conversion.
"""

from dataclasses import dataclass
import math
import re

from .settings import setting
from .settings import Settings
from .settings import SettingsError

FRESH_WATER_DENSITY = 997.0   # kg/m^3
SEA_WATER_DENSITY = 1029.0    # kg/m^3
STANDARD_ATMOSPHERE = 101325.0  # Pa
STANDARD_GRAVITY = 9.80665    # m/s^2
RAW_MAX = 2 ** 24 - 1         # D1 and D2 are 24-bit
_FRAME_ID = re.compile(r'^[A-Za-z_/][A-Za-z0-9_/]{0,63}$')


class SensorError(ValueError):
    """A reading or calibration that cannot be turned into a pressure."""


def crc4(prom):
    """
    CRC-4 of the PROM words, as the datasheet computes it.

    Parameters
    ----------
    prom : sequence of int
        PROM words 0..6 (word 7, if given, is ignored); the CRC nibble of word 0 is ignored.

    Returns
    -------
    int
        The 4-bit CRC.

    """
    words = [int(w) & 0xFFFF for w in prom[:7]] + [0]
    words[0] &= 0x0FFF
    remainder = 0
    for i in range(16):
        byte = (words[i >> 1] & 0x00FF) if i % 2 else (words[i >> 1] >> 8)
        remainder ^= byte
        for _ in range(8):
            remainder = ((remainder << 1) ^ 0x3000) if remainder & 0x8000 else (remainder << 1)
            remainder &= 0xFFFF
    return (remainder >> 12) & 0x000F


def check_prom(prom):
    """Raise SensorError unless ``prom`` holds 7 16-bit words whose CRC-4 matches."""
    if len(prom) < 7:
        raise SensorError(f'PROM needs 7 words (C0..C6), got {len(prom)}')
    for i, word in enumerate(prom[:7]):
        if isinstance(word, bool) or int(word) != word or not 0 <= word <= 0xFFFF:
            raise SensorError(f'PROM word C{i} must be a 16-bit unsigned integer, got {word!r}')
    stored, computed = int(prom[0]) >> 12, crc4(prom)
    if stored != computed:
        raise SensorError(f'PROM CRC mismatch: stored {stored:#x}, computed {computed:#x} '
                          '(bad read or wrong sensor)')


def compensate(d1, d2, prom, second_order=True):
    """
    Pressure and temperature from raw conversions (datasheet, MS5837-30BA).

    Parameters
    ----------
    d1, d2 : int
        Raw 24-bit pressure and temperature conversions.
    prom : sequence of int
        PROM words C0..C6 (checked with :func:`check_prom`).
    second_order : bool, optional
        Apply the second-order temperature compensation (default True).

    Returns
    -------
    tuple of float
        ``(pressure_pa, temperature_c)``.

    """
    check_prom(prom)
    for name, raw in (('D1', d1), ('D2', d2)):
        if isinstance(raw, bool) or int(raw) != raw or not 0 < raw <= RAW_MAX:
            raise SensorError(f'{name} must be a 24-bit reading above 0, got {raw!r}')
    c = [int(w) for w in prom]
    d1, d2 = int(d1), int(d2)
    # Integer arithmetic with floor division reproduces the datasheet's worked example.
    dt = d2 - c[5] * 2 ** 8
    temp = 2000 + dt * c[6] // 2 ** 23
    off = c[2] * 2 ** 16 + (c[4] * dt) // 2 ** 7
    sens = c[1] * 2 ** 15 + (c[3] * dt) // 2 ** 8
    if second_order:
        if temp < 2000:
            ti = 3 * dt * dt // 2 ** 33
            offi = 3 * (temp - 2000) ** 2 // 2
            sensi = 5 * (temp - 2000) ** 2 // 2 ** 3
            if temp < -1500:
                offi += 7 * (temp + 1500) ** 2
                sensi += 4 * (temp + 1500) ** 2
        else:
            ti = 2 * dt * dt // 2 ** 37
            offi = (temp - 2000) ** 2 // 2 ** 4
            sensi = 0
        temp -= ti
        off -= offi
        sens -= sensi
    pressure = (d1 * sens // 2 ** 21 - off) // 2 ** 13  # 0.1 mbar = 10 Pa
    return pressure * 10.0, temp / 100.0


@dataclass(frozen=True)
class DepthSettings(Settings):
    """Pressure-to-depth conversion."""

    fluid_density: float = setting(
        SEA_WATER_DENSITY, 'kg/m^3', 'Water density: 997 fresh, 1029 sea', low=900.0,
        high=1100.0, runtime=True)
    gravity: float = setting(STANDARD_GRAVITY, 'm/s^2', 'Local gravity', low=9.7, high=9.9)
    surface_pressure: float = setting(
        STANDARD_ATMOSPHERE, 'Pa', 'Pressure at the surface (atmospheric); set by a tare',
        low=50000.0, high=120000.0, runtime=True)
    sensor_frame: str = setting(
        'payload', '', 'Frame id stamped on the pressure messages: where the sensor is')

    def check(self):
        """Refuse a frame id that is not a ROS frame name."""
        if not _FRAME_ID.match(self.sensor_frame):
            raise SettingsError(f'sensor_frame: {self.sensor_frame[:40]!r} is not a frame name '
                                '(letters, digits, _ and /, at most 64, not starting with a '
                                'digit)')


class DepthConverter:
    """
    Hydrostatic depth from absolute pressure, with a tareable surface reference.

    Parameters
    ----------
    settings : DepthSettings

    """

    def __init__(self, settings=None):
        self.settings = settings or DepthSettings()
        self.surface_pressure = self.settings.surface_pressure

    def retune(self, settings):
        """Take new :class:`DepthSettings` while running (the surface pressure too)."""
        self.settings = settings
        self.surface_pressure = settings.surface_pressure

    @property
    def pascal_per_metre(self):
        """Pressure per metre of depth, Pa/m."""
        return self.settings.fluid_density * self.settings.gravity

    def depth(self, pressure):
        """
        Depth for an absolute pressure.

        Parameters
        ----------
        pressure : float
            Absolute pressure, Pa.

        Returns
        -------
        float
            Depth below the surface, m (negative above it).

        """
        if not math.isfinite(pressure):
            raise SensorError(f'pressure must be finite, got {pressure!r}')
        return (pressure - self.surface_pressure) / self.pascal_per_metre

    def pressure(self, depth):
        """Return the absolute pressure in Pa at a depth in m; the inverse of :meth:`depth`."""
        return self.surface_pressure + depth * self.pascal_per_metre

    def tare(self, surface_pressure):
        """Take ``surface_pressure`` (Pa) as depth zero, e.g. with the payload at the surface."""
        spec = DepthSettings.specs()['surface_pressure'][1]
        low, high = spec.low, spec.high
        if not (math.isfinite(surface_pressure) and low <= surface_pressure <= high):
            raise SensorError(f'tare pressure {surface_pressure!r} Pa is not a plausible '
                              f'surface pressure ({low:g} .. {high:g} Pa)')
        self.surface_pressure = float(surface_pressure)
