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
The preview codec: setpoints ahead, m, as std_msgs/Float64MultiArray with their spacing, s.

The spacing travels in the dimension label, ``depth_setpoint_m every 0.05 s``.
"""

import array
import re

from std_msgs.msg import Float64MultiArray
from std_msgs.msg import MultiArrayDimension

_PREVIEW_LABEL = re.compile(r'^depth_setpoint_m every ([0-9.eE+-]+) s$')


def preview_message(values, spacing):
    """
    Wrap preview setpoints (m, ``spacing`` s apart, the first one now) as Float64MultiArray.

    The spacing travels in the dimension label, ``depth_setpoint_m every 0.05 s``.
    """
    message = Float64MultiArray()
    message.layout.dim = [MultiArrayDimension(
        label=f'depth_setpoint_m every {spacing!r} s', size=len(values), stride=len(values))]
    # An array.array of doubles is taken as is; a list is checked element by element.
    message.data = array.array('d', values)
    return message


def preview_from_message(message):
    """Return ``(values, spacing)`` of a preview message; raise ValueError if malformed."""
    dims = message.layout.dim
    match = _PREVIEW_LABEL.match(dims[0].label) if len(dims) == 1 else None
    if match is None:
        raise ValueError('preview layout must be one dimension labelled '
                         '"depth_setpoint_m every <spacing> s"')
    spacing = float(match.group(1))
    if not spacing > 0.0 or len(message.data) < 2:
        raise ValueError('preview needs a positive spacing and at least 2 setpoints')
    return message.data, spacing
