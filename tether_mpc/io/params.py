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
Parameter and cast files without ROS: read and checked; the defaults file and table made.

A parameter file is keyed by node name, each with ``ros__parameters``; the wildcard key ``/**``
applies to every node (the winch limits live there, since several nodes need them), and a
node's own section overrides it, as ``--params-file`` does in ROS 2. Which settings classes a
node's parameters fill is declared once, in :data:`tether_mpc.core.node_settings.NODE_SETTINGS`.
"""

from pathlib import Path
import re
import sys

import yaml

from ..core.node_settings import NODE_SETTINGS
from ..core.node_settings import SHARED_SETTINGS
from ..core.settings import name_list
from ..core.settings import quote
from ..core.settings import SettingsError
from ..core.settings import shorten
from ..core.trajectory import CastPlanError
from ..core.trajectory import check_plan_size
from ..core.trajectory import MAX_PLAN_CHARS
from ..core.trajectory import MAX_PLAN_VALUES
from ..core.trajectory import takes_no_time

WILDCARD = '/**'
# Node keys written so that a node matches in any namespace (a plain `name:` key does not).
NODE_KEY = '/**/{node}'


# Bounds of any YAML text a tool or node reads (parameter files, cast plans), so that no text
# can stall or exhaust a reader: its size, how deep it nests, and how many values it holds once
# its aliases are expanded (a "billion laughs" text is a few hundred bytes).
YAML_MAX_CHARS = 1024 * 1024
YAML_MAX_DEPTH = 64
YAML_MAX_VALUES = 100000


class YamlRefused(yaml.YAMLError):
    """YAML text beyond the bounds a reader accepts."""


class _Loader(yaml.SafeLoader):
    """
    Safe YAML loader within the bounds above.

    It also reads ``1e-4`` (no dot) as a number, as users write it.
    """

    def __init__(self, stream, max_values=YAML_MAX_VALUES):
        super().__init__(stream)
        self.max_values = max_values
        self._depth = 0
        self._composed = 0

    def compose_node(self, parent, index):
        # The composer recurses per level: bound it before Python's recursion limit does.
        self._depth += 1
        self._composed += 1  # and stop reading a text of too many values early
        try:
            if self._depth > YAML_MAX_DEPTH:
                raise YamlRefused(f'nested more than {YAML_MAX_DEPTH} levels deep')
            if self._composed > self.max_values:
                raise YamlRefused(f'more than {self.max_values} values')
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def get_single_node(self):
        node = super().get_single_node()
        if node is not None:
            _check_expanded(node, self.max_values)
        return node


_Loader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$'),
    list('-+0123456789'))


def _children(node):
    if isinstance(node, yaml.SequenceNode):
        return node.value
    if isinstance(node, yaml.MappingNode):
        return [child for pair in node.value for child in pair]
    return []


def _check_expanded(root, max_values):
    """Refuse a node graph whose aliases expand past the bounds, or refer to themselves."""
    sizes = {}  # id(node): (values, depth) once expanded; nodes are shared by aliases
    expanding = set()
    stack = [(root, False)]
    while stack:  # depth first, without recursion: an alias chain may nest far
        node, children_done = stack.pop()
        key = id(node)
        if children_done:
            children = [sizes[id(child)] for child in _children(node)]
            values = 1 + sum(size for size, _ in children)
            depth = 1 + max((depth for _, depth in children), default=0)
            if values > max_values:
                raise YamlRefused(f'more than {max_values} values once its aliases are '
                                  'expanded')
            if depth > YAML_MAX_DEPTH:
                raise YamlRefused(f'nested more than {YAML_MAX_DEPTH} levels deep once its '
                                  'aliases are expanded')
            sizes[key] = (values, depth)
            expanding.discard(key)
        elif key not in sizes:
            if key in expanding:
                raise YamlRefused('an alias refers to the value that holds it')
            expanding.add(key)
            stack.append((node, True))
            stack.extend((child, False) for child in _children(node))


def _yaml_problem(error):
    """Return what is wrong with YAML text, on one short line, with where it is."""
    if isinstance(error, yaml.MarkedYAMLError):
        text = ' '.join(part for part in (error.context, error.problem) if part)
        mark = error.problem_mark or error.context_mark
        if mark is not None:
            text += f' (line {mark.line + 1}, column {mark.column + 1})'
    else:
        text = str(error)
    return shorten(text, 160)


def load_yaml_text(text, what, max_chars=YAML_MAX_CHARS, error=SettingsError,
                   max_values=YAML_MAX_VALUES):
    """
    Read YAML text within the bounds every reader of the package keeps.

    Parameters
    ----------
    text : str
        The text.
    what : str
        What it is, for the message (``'cast plan'``, ``'parameter file P'``).
    max_chars : int
        Longest text accepted, characters.
    error : type
        Exception raised for text refused: too long, not YAML, or past the bounds.
    max_values : int
        Most values (scalars, lists, mappings) the text may hold, its aliases expanded.

    """
    if not isinstance(text, str):
        raise error(f'{what}: expected text, got {type(text).__name__}')
    if len(text) > max_chars:
        raise error(f'{what} is {len(text)} characters long, more than the {max_chars} '
                    'accepted')
    loader = _Loader(text, max_values)
    try:
        return loader.get_single_data()
    except yaml.YAMLError as problem:
        raise error(f'{what} is not valid YAML: {_yaml_problem(problem)}') from None
    except (ValueError, OverflowError, RecursionError) as problem:  # e.g. a 5000-digit integer
        raise error(f'{what} is not valid YAML: {shorten(problem, 160)}') from None
    finally:
        loader.dispose()


def read_text(path, what, max_chars=YAML_MAX_CHARS, error=SettingsError):
    """Return the UTF-8 text of file ``path``, refused (``error``) above ``max_chars`` bytes."""
    try:
        with open(path, 'rb') as stream:
            data = stream.read(max_chars + 1)
    except OSError as problem:
        raise error(f'cannot read {what} {path}: {problem.strerror}') from None
    if len(data) > max_chars:
        raise error(f'{what} {path} is larger than the {max_chars} bytes accepted')
    try:
        return data.decode('utf-8')
    except UnicodeDecodeError as problem:
        raise error(f'{what} {path} is not UTF-8 text (byte {problem.start})') from None


def node_specs(node):
    """
    Return ``{name: Spec}`` of one node's parameters (``/**``: the shared ones).

    Per node, because two nodes' settings may use one name for different things
    (``noise_std``: the plant's noise, the controller's expected noise).
    """
    classes = SHARED_SETTINGS if node == WILDCARD else NODE_SETTINGS.get(node, ())
    return {name: spec for cls in classes for name, (_, spec) in cls.specs().items()}


def config_dir():
    """Return the package's config folder: the source tree's, or the installed share/ one."""
    here = Path(__file__).resolve()
    candidates = [here.parents[2] / 'config']
    candidates += [parent / 'share' / 'tether_mpc' / 'config' for parent in here.parents]
    candidates.append(Path(sys.prefix) / 'share' / 'tether_mpc' / 'config')
    for candidate in candidates:
        if (candidate / 'tether_mpc.yaml').is_file():
            return candidate
    raise FileNotFoundError('tether_mpc config folder not found (source tree or share/)')


def _read_yaml(path, what, max_chars=YAML_MAX_CHARS, error=SettingsError,
               max_values=YAML_MAX_VALUES):
    return load_yaml_text(read_text(path, what, max_chars, error), f'{what} {path}', max_chars,
                          error, max_values)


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
            raise SettingsError(f'parameter file {path}: {shorten(key)} needs a '
                                'ros__parameters section')
        params = section['ros__parameters'] or {}
        if not isinstance(params, dict):
            raise SettingsError(f'parameter file {path}: {shorten(key)}.ros__parameters must be '
                                'a mapping')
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
        raise SettingsError(f'--set {quote(text)}: expected NODE.PARAM=VALUE, e.g. '
                            'sim_plant.noise_std=0.01')
    value = load_yaml_text(raw, f'--set {quote(text)}: the value')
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
        raise SettingsError(f'unknown node {quote(node)} (known: {", ".join(NODE_SETTINGS)})')
    classes = NODE_SETTINGS[node]
    values = node_parameters(merged, node)
    known = _known_names(classes)
    own = merged.get(node, {})
    unknown = sorted((name for name in own if name not in known), key=str)
    if unknown:
        raise SettingsError(f'{node}: unknown parameter(s) {name_list(unknown)}')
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
            raise SettingsError(f'unknown node {quote(node)} in parameters (known: '
                                f'{", ".join(NODE_SETTINGS)})')
    every_class = [cls for classes in NODE_SETTINGS.values() for cls in classes]
    unknown = sorted(set(merged.get(WILDCARD, {})) - _known_names(every_class), key=str)
    if unknown:
        raise SettingsError(f'{WILDCARD}: unknown parameter(s) {name_list(unknown)}')


def _yaml_value(value):
    if isinstance(value, tuple):
        value = list(value)
    text = yaml.safe_dump(value, default_flow_style=True, width=10 ** 6).strip()
    return text[:-4].strip() if text.endswith('\n...') else text


def render_parameter_file(merged, comments=False, node_key='{node}'):
    """
    Write merged parameters ``{node: {param: value}}`` as ROS 2 parameter-file text.

    Parameters
    ----------
    merged : dict
        As :func:`collect_parameters` returns; the wildcard section is written first.
    comments : bool
        Put each setting's description, unit and range above it.
    node_key : str
        How a node's key is written; ``'/**/{node}'`` matches the node in any namespace.

    """
    lines = []
    for node in sorted(merged, key=lambda n: (n != WILDCARD, list(NODE_SETTINGS).index(n)
                                              if n in NODE_SETTINGS else 0)):
        key = WILDCARD if node == WILDCARD else node_key.format(node=node)
        lines += [f"'{key}':" if key.startswith('/') else f'{key}:', '  ros__parameters:']
        specs = node_specs(node)
        for name, value in merged[node].items():
            spec = specs.get(name)
            if comments and spec is not None:
                lines.append(f'    # {spec.describe()}')
            if value == () or value == []:
                lines.append(f'    # {name}: []  (empty by default; ROS 2 parameter files '
                             'cannot hold an empty list)')
            else:
                lines.append(f'    {name}: {_yaml_value(value)}')
        lines.append('')
    return '\n'.join(lines)


def default_parameters():
    """Return every node's parameters at their defaults, the shared ones under ``/**``."""
    merged = {WILDCARD: {}}
    for cls in SHARED_SETTINGS:
        merged[WILDCARD].update({k: d for k, (d, _) in cls.specs().items()})
    for node, classes in NODE_SETTINGS.items():
        merged[node] = {k: d for cls in classes if cls not in SHARED_SETTINGS
                        for k, (d, _) in cls.specs().items()}
    return merged


DEFAULTS_HEADER = """\
# Parameters of every tether_mpc node, at their defaults (ROS 2 --params-file format).
# The /** section applies to every node: the winch limits several nodes need.
# A node's own section ('/**/NODE': matches the node under any namespace) overrides it. The
# offline simulator reads this file the same way.
# Generated by `python -m tether_mpc.io.params --defaults`; a test keeps it in step with the code.
"""


def defaults_text():
    """Return the text of ``config/tether_mpc.yaml``: every parameter at its default."""
    return DEFAULTS_HEADER + render_parameter_file(default_parameters(), comments=True,
                                                   node_key=NODE_KEY)


def _markdown_value(value):
    if value == ():
        return '(none)'
    return f'`{_yaml_value(value)}`' if value != '' else "`''`"


def parameters_markdown():
    """Return the table of docs/parameters.md: every node's parameters, from the specs."""
    rows = ['| node | parameter | default | unit | range | set while running | meaning |',
            '|---|---|---|---|---|---|---|']
    for node, values in default_parameters().items():
        specs = node_specs(node)
        for name, default in values.items():
            spec = specs[name]
            if spec.choices:
                limits = ', '.join(spec.choices)
            elif spec.low is not None or spec.high is not None:
                low = '' if spec.low is None else f'{spec.low:g}'
                high = '' if spec.high is None else f'{spec.high:g}'
                limits = f'{low} .. {high}'
            else:
                limits = ''
            rows.append(f'| `{node}` | `{name}` | {_markdown_value(default)} | {spec.unit} | '
                        f'{limits} | {"yes" if spec.runtime else ""} | {spec.description} |')
    return '\n'.join(rows) + '\n'


def load_cast(path):
    """
    Read a cast plan YAML file (validated when a Trajectory is made from it).

    Beyond the YAML bounds, a file is refused above ``MAX_PLAN_CHARS`` bytes,
    ``MAX_PLAN_VALUES`` values or ``MAX_SEGMENTS`` segments, and when it would take no time at
    all (nothing to run).
    """
    plan = check_plan_size(_read_yaml(path, 'cast plan', MAX_PLAN_CHARS, CastPlanError,
                                      MAX_PLAN_VALUES))
    if takes_no_time(plan):
        raise CastPlanError(f'cast plan {path}: it takes no time (no move, no hold): nothing '
                            'to run')
    return plan


def parse_cast(text):
    """
    Read a cast plan from YAML (or JSON) text, as sent on the ``cast_plan`` topic.

    Beyond the YAML bounds, refused above ``MAX_PLAN_CHARS`` characters, ``MAX_PLAN_VALUES``
    values or ``MAX_SEGMENTS`` segments.
    """
    return check_plan_size(load_yaml_text(text, 'cast plan', MAX_PLAN_CHARS, CastPlanError,
                                          MAX_PLAN_VALUES))


def main(argv=None):
    """Print the defaults (``--defaults``) or the parameter table (``--markdown``); check files."""
    import argparse
    parser = argparse.ArgumentParser(
        prog='python -m tether_mpc.io.params',
        description='Check parameter files (and --set overrides) as the nodes would read them.')
    parser.add_argument('files', nargs='*', help='ROS 2 parameter file; later ones win')
    parser.add_argument('--set', action='append', default=[], metavar='NODE.PARAM=VALUE',
                        help='override one parameter, value as YAML; repeatable')
    parser.add_argument('--defaults', action='store_true',
                        help='print config/tether_mpc.yaml: every parameter at its default')
    parser.add_argument('--markdown', action='store_true',
                        help='print the table of docs/parameters.md')
    args = parser.parse_args(argv)
    if args.defaults:
        print(defaults_text(), end='')
        return 0
    if args.markdown:
        print(parameters_markdown(), end='')
        return 0
    try:
        merged = collect_parameters(args.files, args.set)
        check_nodes(merged)
        for node in NODE_SETTINGS:
            node_settings(merged, node)
    except SettingsError as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    print('ok: ' + ', '.join(args.files + [f'--set {quote(text)}' for text in args.set]))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
