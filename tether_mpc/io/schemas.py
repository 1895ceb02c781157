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
The JSON Schemas of the JSON-in-``std_msgs/String`` messages, as installed with the package.

Each topic's schema is ``tether_mpc/schemas/<file>`` in the Python package (and, on a ROS
install, ``share/tether_mpc/schemas/<file>``): :data:`SCHEMA_FILES` names them.
"""

import json
from pathlib import Path

from ..core.json_schema import check_schema
from ..core.json_schema import validate

SCHEMA_DIR = Path(__file__).resolve().parents[1] / 'schemas'
# Topic (relative to the buoy's namespace) -> its schema's file.
SCHEMA_FILES = {
    'cast_state': 'cast_state.json',
    'winch/safety': 'winch_safety.json',
    'controller_status': 'controller_status.json',
    'command_result': 'command_result.json',
    'hold_event': 'hold_event.json',
    'mission_state': 'mission_state.json',
}


def load_schema(topic):
    """Return the schema (a dict) of ``topic``'s messages, checked to be one we can apply."""
    path = SCHEMA_DIR / SCHEMA_FILES[topic]
    schema = json.loads(path.read_text(encoding='utf-8'))
    check_schema(schema)
    return schema


def check_message(topic, text):
    """
    Check the JSON text of a message on ``topic`` against its schema; return the object.

    Raises
    ------
    ValueError
        If ``text`` is not a JSON object, or does not satisfy the schema (every reason given).

    """
    value = json.loads(text)
    validate(value, load_schema(topic))
    return value


__all__ = ['check_message', 'load_schema', 'SCHEMA_DIR', 'SCHEMA_FILES']
