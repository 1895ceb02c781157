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
Mission files: read through the package's bounded YAML loader, casts inlined, checked.

A refusal names the line: the core's key path (``casts[1].plan: segment 2: ...``) is looked
up in the YAML's node marks, so the message reads ``mission M line 14: casts[1].plan: segment
2: depth 40 m is past the maximum depth 10 m``. A cast given as ``file:`` is read (relative to
the mission file) and inlined, so the mission node only ever sees inline plans.
"""

from pathlib import Path

import yaml

from .params import _Loader
from .params import load_cast
from .params import load_yaml_text
from .params import read_text
from ..core.mission import MissionError
from ..core.mission import parse_mission
from ..core.trajectory import CastPlanError

# A mission's text (its casts inline) and the values in it.
MAX_MISSION_CHARS = 256 * 1024
MAX_MISSION_VALUES = 100000


def _mark(text, path):
    """Return the 1-based line of the deepest node of ``path`` in YAML ``text`` (or None)."""
    loader = _Loader(text, MAX_MISSION_VALUES)
    try:
        node = loader.get_single_node()
    except (yaml.YAMLError, ValueError, RecursionError):
        return None
    finally:
        loader.dispose()
    line = None if node is None else node.start_mark.line + 1
    for key in path:
        child = None
        if isinstance(node, yaml.MappingNode):
            for key_node, value_node in node.value:
                if key_node.value == str(key):
                    child = value_node
                    line = key_node.start_mark.line + 1
                    break
        elif isinstance(node, yaml.SequenceNode) and isinstance(key, int):
            if 0 <= key < len(node.value):
                child = node.value[key]
                line = child.start_mark.line + 1
        if child is None:
            break
        node = child
    return line


def parse_mission_text(text, settings=None, base=None, what='mission'):
    """
    Read and check a mission from YAML text; return a :class:`~tether_mpc.core.mission.Mission`.

    Parameters
    ----------
    text : str
        The mission's YAML (or JSON) text.
    settings : dict, optional
        ``{class: instance}``: the winch limits, depth envelope and trajectory settings the
        plans are checked with.
    base : str or Path, optional
        Folder that ``file:`` casts are relative to; None: ``file:`` casts are refused (the
        mission topic takes inline plans only).
    what : str
        What it is, for the message (``mission FILE``).

    Raises
    ------
    MissionError
        With the line named (``mission FILE line N: casts[1].plan: ...``).

    """
    data = load_yaml_text(text, what, MAX_MISSION_CHARS, MissionError, MAX_MISSION_VALUES)
    try:
        if base is not None:
            data = _inlined(data, Path(base))
        return parse_mission(data, settings)
    except MissionError as error:
        line = _mark(text, error.path)
        named = MissionError((), f'{what}{"" if line is None else f" line {line}"}: {error}')
        named.path = error.path
        raise named from None


def _inlined(data, base):
    """Return ``data`` with each ``{file: ...}`` cast replaced by ``{plan: <its content>}``."""
    if not isinstance(data, dict) or not isinstance(data.get('casts'), list):
        return data
    casts = []
    for index, cast in enumerate(data['casts']):
        if isinstance(cast, dict) and 'file' in cast and 'plan' not in cast:
            name = cast['file']
            if not isinstance(name, str) or not name:
                raise MissionError(('casts', index, 'file'), 'expected a file name')
            path = base / name
            try:
                plan = load_cast(str(path))
            except CastPlanError as error:
                raise MissionError(('casts', index, 'file'), str(error)) from None
            cast = {key: value for key, value in cast.items() if key != 'file'}
            cast['plan'] = plan
        casts.append(cast)
    return dict(data, casts=casts)


def load_mission(path, settings=None):
    """
    Read a mission file (``file:`` casts relative to it); return the checked Mission.

    Raises
    ------
    MissionError
        If it cannot be read or is refused; the message names the file and the line.

    """
    text = read_text(path, 'mission', MAX_MISSION_CHARS, MissionError)
    return parse_mission_text(text, settings, Path(path).resolve().parent, f'mission {path}')


def mission_text(mission):
    """Return a checked mission as YAML text with its casts inline (for the mission topic)."""
    return yaml.safe_dump(mission.data, sort_keys=False, default_flow_style=None, width=99)


__all__ = ['MAX_MISSION_CHARS', 'load_mission', 'mission_text', 'parse_mission_text']
