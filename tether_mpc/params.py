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
ROS 2 parameter files for the nodes and the offline simulator, read without ROS.

A parameter file is keyed by node name, each with ``ros__parameters``; the wildcard key ``/**``
applies to every node (the winch limits live there, since several nodes need them), and a
node's own section overrides it, as ``--params-file`` does in ROS 2. Which settings classes a
node's parameters fill is declared once here, in :data:`NODE_SETTINGS`.
"""

import re

import yaml

from .core.dmc import DmcSettings
from .core.ms5837 import DepthSettings
from .core.plant import PlantSettings
from .core.settings import SettingsError
from .core.settings import WinchLimits
from .core.trajectory import CastPlanError
from .core.trajectory import TrajectorySettings

WILDCARD = '/**'


class _Loader(yaml.SafeLoader):
    """YAML loader that also reads ``1e-4`` (no dot) as a number, as users write it."""


_Loader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$'),
    list('-+0123456789'))


def _load_yaml_text(text):
    return yaml.load(text, Loader=_Loader)  # noqa: S506 (a SafeLoader subclass)


# The settings classes each node declares as parameters, in declaration order.
NODE_SETTINGS = {
    'depth_sensor': (DepthSettings,),
    'trajectory_publisher': (TrajectorySettings, WinchLimits),
    'dmc_controller': (DmcSettings, WinchLimits),
    'stepper_pfm': (WinchLimits,),
    'sim_plant': (PlantSettings, WinchLimits),
}


def _read_yaml(path, what):
    try:
        with open(path, encoding='utf-8') as stream:
            return _load_yaml_text(stream)
    except OSError as error:
        raise SettingsError(f'cannot read {what} {path}: {error.strerror}') from None
    except yaml.YAMLError as error:
        raise SettingsError(f'{what} {path} is not valid YAML: {error}') from None


def _flatten(prefix, values, out):
    for key, value in values.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            _flatten(name + '.', value, out)
        else:
            out[name] = value


def read_parameter_file(path):
    """
    Read a ROS 2 parameter file into ``{node_name: {parameter: value}}``.

    Namespaced node keys (``/buoy3/dmc_controller``) are reduced to the node name.
    """
    data = _read_yaml(path, 'parameter file')
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise SettingsError(f'parameter file {path}: expected node names at the top level')
    nodes = {}
    for key, section in data.items():
        node = str(key) if str(key) == WILDCARD else str(key).rstrip('/').split('/')[-1]
        if not isinstance(section, dict) or 'ros__parameters' not in section:
            raise SettingsError(f'parameter file {path}: {key} needs a ros__parameters section')
        params = section['ros__parameters'] or {}
        if not isinstance(params, dict):
            raise SettingsError(f'parameter file {path}: {key}.ros__parameters must be a mapping')
        _flatten('', params, nodes.setdefault(node, {}))
    return nodes


def parse_override(text):
    """
    Parse ``NODE.PARAM=VALUE`` (VALUE read as YAML) into ``(node, param, value)``.

    ``NODE`` may be ``/**`` for every node.
    """
    name, sep, raw = text.partition('=')
    node, dot, param = name.strip().partition('.')
    if not (sep and dot and node and param):
        raise SettingsError(f'--set {text!r}: expected NODE.PARAM=VALUE, e.g. '
                            'sim_plant.noise_std=0.01')
    try:
        value = _load_yaml_text(raw)
    except yaml.YAMLError:
        raise SettingsError(f'--set {text!r}: the value is not valid YAML') from None
    return node, param, value


def collect_parameters(paths=(), overrides=()):
    """Merge parameter files and ``NODE.PARAM=VALUE`` overrides, later ones winning."""
    merged = {}
    for path in paths:
        for node, params in read_parameter_file(path).items():
            merged.setdefault(node, {}).update(params)
    for text in overrides:
        node, param, value = parse_override(text)
        merged.setdefault(node, {})[param] = value
    return merged


def node_parameters(merged, node):
    """Return the parameters one node sees: the wildcard section, then its own."""
    values = dict(merged.get(WILDCARD, {}))
    values.update(merged.get(node, {}))
    return values


def _known_names(classes):
    """Return the set of parameter names the settings ``classes`` declare."""
    return set().union(*(cls.specs() for cls in classes))


def node_settings(merged, node):
    """
    Build the settings objects of one node from merged parameters.

    Returns
    -------
    dict
        ``{settings_class: instance}``.

    Raises
    ------
    SettingsError
        For an unknown node, an unknown parameter, or a value a setting refuses.

    """
    if node not in NODE_SETTINGS:
        raise SettingsError(f'unknown node {node!r} (known: {", ".join(NODE_SETTINGS)})')
    classes = NODE_SETTINGS[node]
    values = node_parameters(merged, node)
    known = _known_names(classes)
    own = merged.get(node, {})
    unknown = sorted(name for name in own if name not in known)
    if unknown:
        raise SettingsError(f'{node}: unknown parameter(s) {", ".join(unknown)}')
    built = {}
    for cls in classes:
        try:
            built[cls] = cls.from_mapping(values, strict=False)
        except SettingsError as error:
            raise SettingsError(f'{node}: {error}') from None
    return built


def check_nodes(merged):
    """Raise SettingsError for any node section no node of the package reads."""
    for node in merged:
        if node != WILDCARD and node not in NODE_SETTINGS:
            raise SettingsError(f'unknown node {node!r} in parameters (known: '
                                f'{", ".join(NODE_SETTINGS)})')
    every_class = [cls for classes in NODE_SETTINGS.values() for cls in classes]
    unknown = sorted(set(merged.get(WILDCARD, {})) - _known_names(every_class))
    if unknown:
        raise SettingsError(f'{WILDCARD}: unknown parameter(s) {", ".join(unknown)}')


def load_cast(path):
    """Read a cast plan YAML file (validated when a Trajectory is made from it)."""
    try:
        return _read_yaml(path, 'cast plan')
    except SettingsError as error:
        raise CastPlanError(str(error)) from None
