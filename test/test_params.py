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


"""Parameter files and overrides, read without ROS."""

from pathlib import Path

import pytest
from tether_mpc.core.settings import SettingsError
from tether_mpc.core.settings import WinchLimits
from tether_mpc.io.params import collect_parameters
from tether_mpc.io.params import NODE_SETTINGS
from tether_mpc.io.params import node_settings
from tether_mpc.io.params import parse_override
from tether_mpc.io.params import read_parameter_file
from tether_mpc.io.params import WILDCARD
import yaml

CONFIG = Path(__file__).resolve().parents[1] / 'config'


def test_the_defaults_file_holds_every_setting_at_its_default():
    nodes = read_parameter_file(CONFIG / 'tether_mpc.yaml')
    for node, classes in NODE_SETTINGS.items():
        seen = {**nodes.get(WILDCARD, {}), **nodes.get(node, {})}
        for cls in classes:
            for name, (default, _) in cls.specs().items():
                if default == ():
                    continue  # an empty list cannot be written in a ROS 2 parameter file
                assert seen[name] == default, f'{node}.{name}'


@pytest.mark.parametrize('path', sorted(CONFIG.glob('*.yaml')), ids=lambda p: p.name)
def test_every_shipped_parameter_file_is_valid(path):
    merged = collect_parameters([path])
    for node in NODE_SETTINGS:
        node_settings(merged, node)


def test_wildcard_applies_to_every_node_and_a_node_section_overrides_it():
    merged = collect_parameters([], ['/**.max_pulse_rate=1000.0',
                                     'stepper_pfm.max_pulse_rate=800'])
    assert node_settings(merged, 'dmc_controller')[WinchLimits].max_pulse_rate == 1000.0
    assert node_settings(merged, 'stepper_pfm')[WinchLimits].max_pulse_rate == 800.0


def test_namespaced_node_keys_are_read(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text(yaml.safe_dump({'/buoy3/sim_plant': {'ros__parameters': {'gain': 2e-4}}}))
    assert read_parameter_file(path) == {'sim_plant': {'gain': 2e-4}}


def test_override_values_are_yaml_and_accept_exponents_without_a_dot():
    assert parse_override('sim_plant.displacement_times=[14.0]') == \
        ('sim_plant', 'displacement_times', [14.0])
    assert parse_override('sim_plant.gain=1e-4') == ('sim_plant', 'gain', 1e-4)


@pytest.mark.parametrize('overrides, message', [
    (['sim_plant.gian=1.0'], 'sim_plant: unknown parameter(s) gian'),
    (['dmc_controller.mode=pid'], "dmc_controller: mode: 'pid' is not one of"),
    (['stepper_pfm.max_pulse_rate=-5'], 'max_pulse_rate: -5.0 Hz is below the minimum'),
    (['sim_plant.noise_std=loud'], 'noise_std: expected a number'),
])
def test_bad_parameters_are_refused_with_the_node_and_name(overrides, message):
    merged = collect_parameters([], overrides)
    node = overrides[0].split('.')[0]
    with pytest.raises(SettingsError) as error:
        node_settings(merged, node)
    assert message in str(error.value)


def test_malformed_overrides_and_files_are_refused(tmp_path):
    with pytest.raises(SettingsError, match='expected NODE.PARAM=VALUE'):
        parse_override('gain=3')
    broken = tmp_path / 'broken.yaml'
    broken.write_text('dmc_controller: [1, 2')
    with pytest.raises(SettingsError, match='not valid YAML'):
        read_parameter_file(broken)
    flat = tmp_path / 'flat.yaml'
    flat.write_text('dmc_controller: {mode: dmc}')
    with pytest.raises(SettingsError, match='needs a ros__parameters section'):
        read_parameter_file(flat)
    with pytest.raises(SettingsError, match='cannot read parameter file'):
        read_parameter_file(tmp_path / 'missing.yaml')


def test_the_defaults_file_is_what_the_code_generates():
    from tether_mpc.io.params import defaults_text
    assert (CONFIG / 'tether_mpc.yaml').read_text() == defaults_text(), (
        'regenerate: python -m tether_mpc.io.params --defaults > config/tether_mpc.yaml')


def test_a_rendered_file_reads_back_to_the_same_parameters(tmp_path):
    from tether_mpc.io.params import render_parameter_file
    merged = collect_parameters([CONFIG / 'tank_displacement.yaml'],
                                ['dmc_controller.mode=paper', '/**.max_pulse_rate=1200'])
    path = tmp_path / 'p.yaml'
    path.write_text(render_parameter_file(merged, node_key='/**/{node}'))
    assert read_parameter_file(path) == merged


def test_the_documented_parameter_table_is_what_the_code_declares():
    from tether_mpc.io.params import parameters_markdown
    page = (CONFIG.parent / 'docs' / 'parameters.md').read_text()
    table = page.split('<!-- parameters -->\n')[1].split('<!-- /parameters -->')[0]
    assert table == parameters_markdown(), (
        'regenerate the table in docs/parameters.md: python -m tether_mpc.io.params --markdown')


def test_each_table_row_describes_that_nodes_own_parameter():
    # Two nodes may use one name for different things (noise_std: the plant's noise, the
    # controller's expected noise); each row must carry its own node's meaning.
    from tether_mpc.io.params import parameters_markdown
    rows = {tuple(cell.strip(' `') for cell in line.split('|')[1:3]): line
            for line in parameters_markdown().splitlines()[2:]}
    for node, classes in NODE_SETTINGS.items():
        for cls in classes:
            for name, (_, spec) in cls.specs().items():
                key = (node, name) if (node, name) in rows else (WILDCARD, name)
                assert rows[key].rstrip(' |').endswith(spec.description), (node, name)


def _alias_bomb(levels=9):
    """YAML text of a few hundred bytes that expands to 9 ** levels values."""
    lines = ['a0: &a0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]']
    lines += [f'a{i}: &a{i} [' + ', '.join([f'*a{i - 1}'] * 9) + ']'
              for i in range(1, levels)]
    return '\n'.join(lines) + f'\nsegments: [{{depth: 1.0, hold_time: *a{levels - 1}}}]\n'


HOSTILE_YAML = [
    (_alias_bomb(), 'values once its aliases are expanded'),
    ('segments: &s [{depth: 1.0}, *s]', 'an alias refers to the value that holds it'),
    ('[' * 60000, 'nested more than 64 levels deep'),
    ('segments: [{depth: 1.0, hold_time: ' + '9' * 5000 + '}]', 'is not valid YAML'),
    ('segments: [' + '{depth: 1.0}, ' * 1001 + ']', '1001 segments, more than the 1000'),
    ('segments:\n' + '  - {depth: 1.0, move_time: 1.0}\n' * 200001,
     'more than the 65536 accepted'),
    ('[' + '1,' * 21000 + ']', 'more than 20000 values'),
]


@pytest.mark.parametrize('text, message', HOSTILE_YAML)
def test_hostile_cast_plan_text_is_refused_in_one_short_line(text, message):
    from tether_mpc.core.trajectory import CastPlanError
    from tether_mpc.io.params import parse_cast
    with pytest.raises(CastPlanError) as error:
        parse_cast(text)
    assert message in str(error.value)
    assert '\n' not in str(error.value) and len(str(error.value)) < 250


@pytest.mark.parametrize('text, message', HOSTILE_YAML[:4] + [
    ('[' * 100000, 'nested more than 64 levels deep'),
    ('[' + '1, ' * 110000 + ']', 'more than 100000 values'),
    (b'dmc_controller: \xff\xfe', 'is not UTF-8 text'),
    ('x' * (2 * 1024 * 1024), 'is larger than the 1048576 bytes accepted'),
])
def test_hostile_parameter_files_are_refused_by_the_checker_with_exit_2(text, message,
                                                                        tmp_path, capsys):
    from tether_mpc.io.params import main
    path = tmp_path / 'p.yaml'
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(SettingsError, match=message):
        read_parameter_file(path)
    assert main([str(path)]) == 2
    error = capsys.readouterr().err
    assert message in error and error.count('\n') == 1 and len(error) < 300


@pytest.mark.parametrize('override, message', [
    ('/**.max_depth=' + '9' * 400, 'max_depth: 9999999999...99999999999 is too large a number'),
    ('/**.max_depth=' + _alias_bomb().replace('\n', ', ').join('{}'), 'is not valid YAML'),
    ('dmc_controller.move_weight=' + '[' * 1000, 'nested more than 64 levels deep'),
    ('dmc_controller.move_weight=' + '[0.5, ' * 30 + ']' * 30, 'expected a number, got'),
])
def test_the_checker_refuses_hostile_overrides_in_one_short_line(override, message, capsys):
    from tether_mpc.io.params import main
    assert main(['--set', override]) == 2
    error = capsys.readouterr().err
    assert message in error and error.count('\n') == 1 and len(error) < 300
    assert main(['--set', 'dmc_controller.move_weight=0.01']) == 0


def test_a_cast_file_that_takes_no_time_is_refused_by_the_run_check(tmp_path, capsys):
    from tether_mpc.core.trajectory import CastPlanError
    from tether_mpc.io.params import load_cast
    from tether_mpc.tools.prepare import main
    empty = tmp_path / 'empty.yaml'
    empty.write_text('segments: [{depth: -0.0}]\n')
    with pytest.raises(CastPlanError, match='takes no time'):
        load_cast(empty)
    assert main(['--out', str(tmp_path / 'run'), '--cast', str(empty)]) == 2
    assert 'takes no time' in capsys.readouterr().err
    held = tmp_path / 'held.yaml'
    held.write_text('segments: [{depth: 0.0, hold_time: 1.0}]\n')
    assert load_cast(held) == {'segments': [{'depth': 0.0, 'hold_time': 1.0}]}


def test_range_messages_state_the_rule_and_read_cleanly():
    from tether_mpc.core.settings import DepthEnvelope
    from tether_mpc.core.trajectory import TrajectorySettings
    with pytest.raises(SettingsError, match=r'surface_margin \(2.0 m\) must be less than '
                                            r'max_depth \(1.0 m\)'):
        DepthEnvelope(max_depth=1.0, surface_margin=2.0)
    with pytest.raises(SettingsError) as error:
        TrajectorySettings(speed_fraction=0.0)
    assert str(error.value) == 'speed_fraction: 0.0 is below the minimum 0.05'
