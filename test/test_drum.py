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


"""Layered drum geometry (no ROS)."""

import math

import numpy as np
import pytest

from tether_mpc.core.drum import Drum


def layer_by_layer(drum, cable_out):
    """Wind the cable on layer by layer: the radius of the outermost, by a plain loop."""
    on_drum = drum.cable_length - min(max(cable_out, 0.0), drum.cable_length)
    radius = 0.5 * drum.core_diameter + 0.5 * drum.cable_diameter
    while True:
        layer = drum.turns_per_layer * 2.0 * math.pi * radius
        if on_drum <= layer:
            return radius
        on_drum -= layer
        radius += drum.cable_diameter


def test_cable_leaves_from_the_outermost_partly_filled_layer():
    # 10 turns a layer: layer 0 (centre 0.105 m) holds 6.60 m, layer 1 (0.115 m) 7.23 m.
    drum = Drum(0.2, 0.01, 0.1, 10.0)
    assert drum.turns_per_layer == 10
    assert drum.radius(0.0) == pytest.approx(0.115)  # 10 m on: layer 1 partly filled
    assert drum.radius(4.0) == pytest.approx(0.105)  # 6 m on: within layer 0
    assert drum.radius(10.0) == pytest.approx(0.105)  # all out: where the first layer was
    assert drum.gain_ratio(4.0, 0.0) == pytest.approx(0.105 / 0.115)
    assert drum.gain_ratio(0.0, 0.0) == 1.0


def test_radius_agrees_with_winding_layer_by_layer():
    rng = np.random.default_rng(3)
    for _ in range(200):
        drum = Drum(rng.uniform(0.01, 0.5), rng.uniform(0.0005, 0.02), rng.uniform(0.005, 0.3),
                    rng.uniform(1.0, 500.0))
        for cable_out in rng.uniform(-1.0, drum.cable_length + 1.0, 5):
            assert drum.radius(cable_out) == pytest.approx(layer_by_layer(drum, cable_out))


def test_radius_falls_as_cable_pays_out():
    drum = Drum(0.1, 0.003, 0.05, 300.0)
    radii = [drum.radius(x) for x in np.linspace(0.0, 300.0, 301)]
    assert all(np.diff(radii) <= 0.0)
    assert radii[0] > radii[-1] == pytest.approx(0.05 + 0.0015)


def test_a_drum_narrower_than_the_cable_holds_one_turn_a_layer():
    drum = Drum(0.2, 0.01, 0.004, 5.0)
    assert drum.turns_per_layer == 1


@pytest.mark.parametrize('arguments', [
    (0.0, 0.01, 0.1, 10.0), (0.2, -0.01, 0.1, 10.0), (0.2, 0.01, math.nan, 10.0),
    (0.2, 0.01, 0.1, math.inf), (True, 0.01, 0.1, 10.0), ('0.2', 0.01, 0.1, 10.0)])
def test_bad_geometry_is_refused(arguments):
    with pytest.raises(ValueError, match='must be a'):
        Drum(*arguments)


def test_a_cable_out_that_is_not_a_number_is_refused():
    with pytest.raises(ValueError, match='cable_out'):
        Drum(0.2, 0.01, 0.1, 10.0).radius(math.nan)
