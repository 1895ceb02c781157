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

"""The one way a JSON text message is read: bounded, an object, or refused with a reason."""

import json


def json_object(text, what, max_length):
    """
    Return the JSON object ``text`` holds; raise ValueError with a short reason otherwise.

    Parameters
    ----------
    text : str
        The message's data.
    what : str
        What it is, for the reason (``'cast state'``, ``'winch/safety'``).
    max_length : int
        Longest text read, characters (a real message is far shorter).

    """
    if not isinstance(text, str):
        raise ValueError(f'{what} must be text')
    if len(text) > max_length:
        raise ValueError(f'{what} too long ({len(text)} > {max_length} characters)')
    try:
        value = json.loads(text)
    except (ValueError, RecursionError):
        raise ValueError(f'{what} is not JSON') from None
    if not isinstance(value, dict):
        raise ValueError(f'{what} must be a JSON object')
    return value


__all__ = ['json_object']
