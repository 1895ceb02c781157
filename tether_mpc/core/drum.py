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
Drum geometry: the radius cable leaves a layered winch drum at, as cable pays out.

Cable is wound in layers of ``floor(width / cable_diameter)`` turns (at least one). Layer ``k``
(from 0, on the core) has its cable's centre at ``core_diameter / 2 + (k + 1/2) cable_diameter``.
Cable leaves from the outermost, partly filled layer, so the payout per drum turn (and per
motor pulse) falls by a step each time a layer is emptied.
"""

import math


def _positive(name, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f'{name} must be a number of metres, got {value!r}')
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f'{name} must be a positive, finite number of metres, got {value!r}')
    return float(value)


class Drum:
    """
    A drum with cable wound on it in layers.

    Parameters
    ----------
    core_diameter : float
        Diameter of the bare drum (the core the first layer lies on), m.
    cable_diameter : float
        Diameter of the cable, m.
    width : float
        Width of the drum between its flanges, m.
    cable_length : float
        Total length of cable on the winch, m.

    """

    def __init__(self, core_diameter, cable_diameter, width, cable_length):
        self.core_diameter = _positive('core_diameter', core_diameter)
        self.cable_diameter = _positive('cable_diameter', cable_diameter)
        self.width = _positive('width', width)
        self.cable_length = _positive('cable_length', cable_length)
        self.turns_per_layer = max(1, math.floor(self.width / self.cable_diameter))

    def layers(self, cable_out):
        """
        Return how many layers hold cable with ``cable_out`` m paid out (at least 1).

        The last of them may be partly filled; with all the cable out, the cable leaves from
        the first layer's position.
        """
        if isinstance(cable_out, bool) or not isinstance(cable_out, (int, float)) \
                or not math.isfinite(cable_out):
            raise ValueError(f'cable_out must be a finite number of metres, got {cable_out!r}')
        on_drum = self.cable_length - min(max(float(cable_out), 0.0), self.cable_length)
        # Layers 0..m-1 (centres R + d/2 + k d) hold 2 pi n (m R + d m^2 / 2) of cable (R the
        # core radius, d the cable diameter, n turns a layer): m is the fewest holding on_drum.
        core = 0.5 * self.core_diameter
        d = self.cable_diameter
        per_turn_length = on_drum / (2.0 * math.pi * self.turns_per_layer)

        def holds(m):
            return m * core + 0.5 * d * m * m >= per_turn_length

        m = max(1, math.ceil((-core + math.sqrt(core * core + 2.0 * d * per_turn_length)) / d))
        # The closed form can be off by one through rounding.
        while m > 1 and holds(m - 1):
            m -= 1
        while not holds(m):
            m += 1
        return m

    def radius(self, cable_out):
        """
        Return the radius at which cable leaves the drum, m.

        Parameters
        ----------
        cable_out : float
            Cable paid out, m; clamped to 0 .. ``cable_length`` (the rest is on the drum).

        Returns
        -------
        float
            Radius of the centre of the outermost, partly filled layer, m.

        """
        return 0.5 * self.core_diameter + (self.layers(cable_out) - 0.5) * self.cable_diameter

    def gain_ratio(self, cable_out, reference_cable_out):
        """
        Return ``radius(cable_out) / radius(reference_cable_out)``.

        The payout per motor pulse scales by this from what it was with
        ``reference_cable_out`` m paid out.
        """
        return self.radius(cable_out) / self.radius(reference_cable_out)
