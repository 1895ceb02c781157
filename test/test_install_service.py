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

"""scripts/install_service.sh: the systemd units of one buoy, parsed key by key and verified."""

import os
from pathlib import Path
import shutil
import subprocess

import pytest
from tether_mpc.io.params import read_parameter_file

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / 'scripts' / 'install_service.sh'
MISSION = ROOT / 'config' / 'missions' / 'hourly.yaml'
UNITS = ('tether-buoy3-buoy.service', 'tether-buoy3-recorder.service',
         'tether-buoy3-mission.service', 'tether-buoy3.target')
# The systemd keys the units use, by section: anything else is a typo systemd would ignore.
KEYS = {
    'Unit': {'Description', 'Documentation', 'PartOf', 'After', 'Before', 'Wants',
             'StartLimitIntervalSec', 'StartLimitBurst'},
    'Service': {'Type', 'User', 'WorkingDirectory', 'Environment', 'StandardOutput',
                'StandardError', 'SyslogIdentifier', 'Restart', 'RestartSec',
                'RestartPreventExitStatus', 'ExecStart', 'KillSignal', 'KillMode',
                'TimeoutStopSec', 'SuccessExitStatus'},
    'Install': {'WantedBy'},
}


def _install(tmp_path, *args, out=None):
    env = dict(os.environ, ROS_DOMAIN_ID='42')
    return subprocess.run(
        ['bash', str(SCRIPT), '--namespace', 'buoy3', '--params',
         str(ROOT / 'config' / 'bench.yaml'), '--out', str(out or tmp_path / 'out'), *args],
        capture_output=True, text=True, timeout=120, env=env)


def parse_unit(path):
    """Return ``{section: [(key, value), ...]}`` of a unit file; raise on a malformed line."""
    sections, current = {}, None
    for number, line in enumerate(Path(path).read_text().splitlines(), 1):
        if not line.strip() or line.startswith(('#', ';')):
            continue
        if line.startswith('[') and line.endswith(']'):
            current = sections.setdefault(line[1:-1], [])
            continue
        key, sep, value = line.partition('=')
        if current is None or not sep or key != key.strip() or not key:
            raise ValueError(f'{path}:{number}: not a key=value line in a section: {line!r}')
        current.append((key, value))
    return sections


def _values(sections, section, key):
    return [v for k, v in sections.get(section, []) if k == key]


def test_the_units_have_only_known_keys_and_run_the_buoy_as_the_issue_asks(tmp_path):
    if not MISSION.exists():
        pytest.skip('the mission example (config/missions/hourly.yaml) is not there yet')
    result = _install(tmp_path, '--mission', str(MISSION), '--unit-dir', str(tmp_path / 'u'),
                      '--domain-id', '17', '--one-process')
    assert result.returncode == 0, result.stderr
    units = {name: parse_unit(tmp_path / 'u' / name) for name in UNITS}
    assert sorted(p.name for p in (tmp_path / 'u').iterdir()) == sorted(UNITS)
    for name, sections in units.items():
        for section, pairs in sections.items():
            assert section in KEYS, f'{name}: section [{section}]'
            unknown = {k for k, _ in pairs} - KEYS[section]
            assert not unknown, f'{name} [{section}]: {unknown}'
    target = units['tether-buoy3.target']
    assert _values(target, 'Install', 'WantedBy') == ['multi-user.target']
    assert set(_values(target, 'Unit', 'Wants')[0].split()) == set(UNITS[:3])
    out = tmp_path / 'out'
    for name in UNITS[:3]:
        unit = units[name]
        assert _values(unit, 'Unit', 'PartOf') == ['tether-buoy3.target']
        assert _values(unit, 'Install', 'WantedBy') == ['tether-buoy3.target']
        assert _values(unit, 'Service', 'Restart') == ['on-failure']
        assert float(_values(unit, 'Service', 'RestartSec')[0]) > 0
        assert int(_values(unit, 'Unit', 'StartLimitBurst')[0]) > 1
        assert _values(unit, 'Service', 'StandardOutput') == ['journal']
        assert {'ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST', 'ROS_DOMAIN_ID=17'} <= set(
            _values(unit, 'Service', 'Environment'))
        assert _values(unit, 'Service', 'KillSignal') == ['SIGINT']
        command = _values(unit, 'Service', 'ExecStart')[0].split()
        assert Path(command[0]).is_absolute() and os.access(command[0], os.X_OK)
        assert _values(unit, 'Service', 'WorkingDirectory') == [str(out)]
    buoy = units['tether-buoy3-buoy.service']
    # The motor-first stop: SIGINT to start_buoy.sh alone; the rest killed only after that.
    assert _values(buoy, 'Service', 'KillMode') == ['mixed']
    assert _values(buoy, 'Service', 'SuccessExitStatus') == ['130']
    command = _values(buoy, 'Service', 'ExecStart')[0].split()
    assert command[0] == str(ROOT / 'scripts' / 'start_buoy.sh')
    assert {'--no-recorder', '--no-mission', '--one-process', '--log-stdout'} <= set(command)
    assert command[command.index('--state-dir') + 1] == str(out / 'state')
    # Order: the recorder before the buoy (and stopped after it), the mission after it.
    assert _values(units['tether-buoy3-recorder.service'], 'Unit', 'Before') == [
        'tether-buoy3-buoy.service']
    mission = units['tether-buoy3-mission.service']
    assert 'tether-buoy3-buoy.service' in _values(mission, 'Unit', 'After')
    # Its slots are wall-clock UTC: after the clock's sync, where something provides it.
    assert 'time-sync.target' in _values(mission, 'Unit', 'After')
    assert _values(mission, 'Unit', 'Wants') == ['time-sync.target']
    # The parameters all three run with: checked, with the folders and the mission in them.
    params = read_parameter_file(out / 'service' / 'params.yaml')
    assert params['/**']['state_dir'] == str(out / 'state')
    assert params['recorder']['split'] == 'cast'
    assert params['recorder']['output'] == str(out / 'bags')
    assert params['mission']['mission_file'] == str(MISSION)
    assert params['mission']['data_dir'] == str(out / 'data')
    assert all((out / folder).is_dir() for folder in ('state', 'data', 'bags'))
    _verify(tmp_path / 'u')


def _verify(folder):
    """Run systemd-analyze verify on every unit of ``folder``, where it can run."""
    analyze = shutil.which('systemd-analyze')
    if analyze is None:
        pytest.skip('systemd-analyze is not installed: the units were checked key by key only')
    units = sorted(str(p) for p in Path(folder).iterdir())
    env = dict(os.environ, SYSTEMD_UNIT_PATH=f'{folder}:', SYSTEMD_LOG_LEVEL='notice')
    result = subprocess.run([analyze, 'verify', '--man=no', *units], capture_output=True,
                            text=True, timeout=60, env=env)
    text = result.stdout + result.stderr
    if result.returncode != 0 and 'Failed to initialize manager' in text:
        pytest.skip(f'systemd-analyze verify cannot run here: {text.strip()[:200]}')
    assert result.returncode == 0 and text.strip() == '', text


def test_the_five_nodes_unit_verifies_too_and_without_a_mission(tmp_path):
    result = _install(tmp_path, '--unit-dir', str(tmp_path / 'u'))
    assert result.returncode == 0, result.stderr
    buoy = parse_unit(tmp_path / 'u' / 'tether-buoy3-buoy.service')
    assert '--one-process' not in _values(buoy, 'Service', 'ExecStart')[0]
    assert {'ROS_DOMAIN_ID=42'} <= set(_values(buoy, 'Service', 'Environment'))  # the caller's
    params = read_parameter_file(tmp_path / 'out' / 'service' / 'params.yaml')
    assert params['mission']['mission_file'] == ''  # idle until a mission comes on its topic
    # A folder systemd does not read units from: how to install them, not how to enable them.
    assert f'systemd does not read units from {tmp_path / "u"}: to install' in result.stdout
    assert f'cp {tmp_path / "u"}/tether-buoy3.target {tmp_path / "u"}/tether-buoy3-*.service ' \
        '/etc/systemd/system/' in result.stdout
    assert 'enable --now tether-buoy3.target' in result.stdout
    assert 'To start it at boot' not in result.stdout
    _verify(tmp_path / 'u')


@pytest.mark.parametrize('args, reason', [
    (['--set-nothing'], 'unknown argument --set-nothing'),
    (['--namespace', 'a/b'], 'namespace a/b: a letter'),
    (['--domain-id', '300'], '--domain-id 300: 0 .. 232'),
    (['--mission', '/nonexistent.yaml'], 'no mission file /nonexistent.yaml'),
    (['--user', 'no_such_user_here'], 'no user no_such_user_here'),
])
def test_bad_options_are_refused_before_anything_is_written(tmp_path, args, reason):
    result = _install(tmp_path, '--unit-dir', str(tmp_path / 'u'), *args)
    assert result.returncode == 2
    assert reason in result.stderr
    assert not (tmp_path / 'u').exists()


def test_refused_parameters_or_mission_write_no_unit(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('dmc_controller:\n  ros__parameters:\n    control_horizon: 500\n')
    result = subprocess.run(['bash', str(SCRIPT), '--namespace', 'buoy3', '--params', str(bad),
                             '--out', str(tmp_path / 'out'), '--unit-dir', str(tmp_path / 'u')],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    assert 'control_horizon' in result.stderr and 'nothing written' in result.stderr
    mission = tmp_path / 'mission.yaml'
    mission.write_text('casts: [1, 2\n')
    result = _install(tmp_path, '--unit-dir', str(tmp_path / 'u'), '--mission', str(mission))
    assert result.returncode == 2 and 'mission refused' in result.stderr, result.stderr
    assert not (tmp_path / 'u').exists()


def _too_deep_mission(tmp_path):
    """Write a mission the mission node refuses (a cast past bench.yaml's 10 m); return it."""
    mission = tmp_path / 'too_deep.yaml'
    mission.write_text('name: too_deep\nstart: "2026-12-14T06:00:00Z"\ninterval: 3600\n'
                       'count: 2\ncasts:\n  - plan:\n      segments:\n'
                       '        - {depth: 25.0, hold_time: 30.0}\n        - {depth: 0.0}\n')
    return mission


def test_a_refused_mission_leaves_an_installed_buoy_as_it_was(tmp_path):
    if not MISSION.exists():
        pytest.skip('the mission example (config/missions/hourly.yaml) is not there yet')
    units = tmp_path / 'u'
    result = _install(tmp_path, '--mission', str(MISSION), '--unit-dir', str(units))
    assert result.returncode == 0, result.stderr
    service = tmp_path / 'out' / 'service'
    before = {path: path.read_bytes() for path in [service / 'params.yaml', *units.iterdir()]}
    result = _install(tmp_path, '--mission', str(_too_deep_mission(tmp_path)),
                      '--unit-dir', str(units))
    assert result.returncode == 2
    assert 'past the maximum depth' in result.stderr, result.stderr
    assert 'mission refused: nothing written' in result.stderr
    # Every unit reads service/params.yaml at each restart: it still names the good mission.
    assert {path: path.read_bytes() for path in before} == before
    assert sorted(service.iterdir()) == [service / 'params.yaml']  # no scratch file left
    assert sorted(p.name for p in units.iterdir()) == sorted(UNITS)


def test_a_fresh_install_with_a_refused_mission_writes_nothing(tmp_path):
    if not MISSION.exists():
        pytest.skip('the mission example (config/missions/hourly.yaml) is not there yet')
    result = _install(tmp_path, '--mission', str(_too_deep_mission(tmp_path)),
                      '--unit-dir', str(tmp_path / 'u'))
    assert result.returncode == 2 and 'mission refused' in result.stderr, result.stderr
    assert not (tmp_path / 'out' / 'service' / 'params.yaml').exists()
    assert not (tmp_path / 'out').exists() and not (tmp_path / 'u').exists()


def test_a_unit_folder_it_cannot_write_gets_the_units_staged_and_what_to_run(tmp_path):
    blocked = tmp_path / 'file'
    blocked.write_text('')  # a file: no folder can be made under it, even by root
    result = _install(tmp_path, '--unit-dir', str(blocked / 'units'), '--enable')
    assert result.returncode == 0, result.stderr
    staged = tmp_path / 'out' / 'units'
    assert sorted(p.name for p in staged.iterdir()) == sorted(UNITS)
    assert f'cannot write {blocked / "units"}: as root, run:' in result.stdout
    assert f'cp {staged}/tether-buoy3.target' in result.stdout
    assert '.service /etc/systemd/system/\n' in result.stdout  # not a folder systemd reads


def test_enable_with_units_where_systemd_does_not_look_enables_nothing_and_says_what_to_run(
        tmp_path):
    units = tmp_path / 'u'
    result = _install(tmp_path, '--unit-dir', str(units), '--enable')
    assert result.returncode == 0, result.stderr
    assert f'systemd does not read units from {units}: not enabled: to install them' in \
        result.stdout
    assert f'cp {units}/tether-buoy3.target {units}/tether-buoy3-*.service ' \
        '/etc/systemd/system/' in result.stdout
    assert 'systemctl daemon-reload && systemctl enable --now tether-buoy3.target' in \
        result.stdout
