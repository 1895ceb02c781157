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
from tether_mpc.params import collect_parameters
from tether_mpc.params import NODE_SETTINGS
from tether_mpc.params import node_settings
from tether_mpc.params import parse_override
from tether_mpc.params import read_parameter_file
from tether_mpc.params import WILDCARD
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
    from tether_mpc.params import defaults_text
    assert (CONFIG / 'tether_mpc.yaml').read_text() == defaults_text(), (
        'regenerate: python -m tether_mpc.params --defaults > config/tether_mpc.yaml')


def test_a_rendered_file_reads_back_to_the_same_parameters(tmp_path):
    from tether_mpc.params import render_parameter_file
    merged = collect_parameters([CONFIG / 'tank_displacement.yaml'],
                                ['dmc_controller.mode=paper', '/**.max_pulse_rate=1200'])
    path = tmp_path / 'p.yaml'
    path.write_text(render_parameter_file(merged, node_key='/**/{node}'))
    assert read_parameter_file(path) == merged


def test_the_readme_parameter_table_is_what_the_code_declares():
    from tether_mpc.params import parameters_markdown
    readme = (CONFIG.parent / 'README.md').read_text()
    table = readme.split('<!-- parameters -->\n')[1].split('<!-- /parameters -->')[0]
    assert table == parameters_markdown(), (
        'regenerate the README table: python -m tether_mpc.params --markdown')


def test_each_table_row_describes_that_nodes_own_parameter():
    # Two nodes may use one name for different things (noise_std: the plant's noise, the
    # controller's expected noise); each row must carry its own node's meaning.
    from tether_mpc.params import parameters_markdown
    rows = {tuple(cell.strip(' `') for cell in line.split('|')[1:3]): line
            for line in parameters_markdown().splitlines()[2:]}
    for node, classes in NODE_SETTINGS.items():
        for cls in classes:
            for name, (_, spec) in cls.specs().items():
                key = (node, name) if (node, name) in rows else (WILDCARD, name)
                assert rows[key].rstrip(' |').endswith(spec.description), (node, name)
