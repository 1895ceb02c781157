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
The JSON Schemas of the JSON messages agree with what the nodes send and the parsers read.

Every message the builders make satisfies its schema. Every change of one field of such a
message (removed, or another kind of value) that the topic's parser takes, the schema takes
too, so a ROS tool that validates with the schema never flags a message our readers read; and
what the schema takes but the parser refuses is only the orderings a schema cannot state, which
each schema's description names. No ROS.
"""

import json

import pytest
import test_cast_state
import test_holds
import test_mission
from tether_mpc.core.cast_state import cast_state
from tether_mpc.core.cast_state import parse_cast_state
from tether_mpc.core.holds import hold_event
from tether_mpc.core.holds import parse_hold_event
from tether_mpc.core.json_schema import check_schema
from tether_mpc.core.json_schema import errors
from tether_mpc.core.messages import command_result
from tether_mpc.core.messages import controller_status
from tether_mpc.core.mission import mission_state
from tether_mpc.core.mission import MissionRunner
from tether_mpc.core.safety import NO_DEPTH
from tether_mpc.core.safety import parse_safety
from tether_mpc.core.safety import safety_state
from tether_mpc.core.trajectory import Trajectory
from tether_mpc.io.schemas import check_message
from tether_mpc.io.schemas import load_schema
from tether_mpc.io.schemas import SCHEMA_DIR
from tether_mpc.io.schemas import SCHEMA_FILES
from tether_mpc.nodes.topics import STACK_TOPICS

# Values each field is changed to, of every JSON kind.
OTHER_VALUES = ('x', None, -1, True, 1.5, [], {}, 0, 10 ** 12)
# What the parsers check beyond their schema: orderings between fields.
ORDERED = {
    'cast_state': {'segment', 'segments', 'plan_start', 'hold_start', 'hold_end', 'plan_end'},
    'hold_event': {'start', 'end', 'settled', 'mean_depth', 'min_depth', 'max_depth'},
}
# String topics that carry YAML (a cast plan, a mission), not JSON.
YAML_TOPICS = {'cast_plan', 'mission'}


def _cast_states():
    trajectory = Trajectory(test_cast_state.PLAN, test_cast_state.LIMITS, start_time=100.0)
    settling = Trajectory(
        {'start_depth': 0.0, 'segments': [{'depth': 2.0, 'move_time': 4.0, 'hold_time': 30.0,
                                           'settle': {'tolerance': 0.05, 'time': 2.0}}]},
        test_cast_state.LIMITS, start_time=100.0)
    return ([cast_state(5.0)]
            + [cast_state(now, trajectory, plan=1, source='depth_command 2 m')
               for now in (101.0, 105.0, 108.0, 120.0)]
            + [cast_state(106.0, settling, plan=3, source='cast tank')]
            + [cast_state(106.0, trajectory, plan=2, source='x', paused_depth=1.5)])


def _safety_states():
    return [safety_state(None, False, [], False),
            safety_state('operator stop', True, ['operator stop', 'no depth'], True),
            safety_state(None, False, [], False, released=['operator stop'])]


def _hold_events():
    records, _ = test_holds._run(Trajectory(test_holds.PLAN, test_holds.LIMITS), noise=0.005)
    return [hold_event(record, 60.0, test_holds.WALL) for record in records]


MESSAGES = {
    'cast_state': (_cast_states, parse_cast_state),
    'winch/safety': (_safety_states, parse_safety),
    'hold_event': (_hold_events, parse_hold_event),
}


def _parses(parse, message):
    try:
        parse(json.dumps(message))
    except ValueError:
        return False
    return True


def _changed(message, fields):
    for field in fields:
        removed = dict(message)
        del removed[field]
        yield field, removed
        for value in OTHER_VALUES:
            yield field, {**message, field: value}


def test_every_json_string_topic_has_a_schema_installed_with_the_package():
    strings = {topic for topic, (kind, _) in STACK_TOPICS.items() if kind == 'std_msgs/msg/String'}
    assert set(SCHEMA_FILES) == strings - YAML_TOPICS
    assert sorted(path.name for path in SCHEMA_DIR.glob('*.json')) == sorted(
        SCHEMA_FILES.values())
    for topic in SCHEMA_FILES:
        schema = load_schema(topic)  # checked: only keywords the validator applies
        assert schema['$schema'] == 'https://json-schema.org/draft/2020-12/schema'
        assert schema['title'] == topic and schema['type'] == 'object'
        assert len(schema['description']) > 40


@pytest.mark.parametrize('topic', sorted(MESSAGES))
def test_what_the_nodes_send_satisfies_the_schema_and_it_agrees_with_the_parser(topic):
    build, parse = MESSAGES[topic]
    schema = load_schema(topic)
    messages = build()
    assert messages
    stricter = set()
    for message in messages:
        assert errors(message, schema) == [], message
        assert check_message(topic, json.dumps(message)) == message
        read = parse(json.dumps(message))
        for field, changed in _changed(message, [f for f in message if f in read]):
            parsed, valid = _parses(parse, changed), not errors(changed, schema)
            assert valid or not parsed, (f'{topic}: the parser takes {changed}, the schema '
                                         f'refuses it: {errors(changed, schema)}')
            if valid and not parsed:
                stricter.add(field)
    assert stricter <= ORDERED.get(topic, set()), stricter
    for field in stricter:
        assert field in schema['description'], field


def test_the_hold_event_schema_refuses_the_malformed_events_the_parser_refuses():
    refused = [test_holds._event(**changes) for changes in (
        {'event': 'began'}, {'plan': 0}, {'segment': True}, {'source': 5}, {'source': 'x' * 201},
        {'start': KeyError}, {'end': None}, {'settled': None}, {'settle': 'yes'},
        {'ended': 'late'}, {'samples': -1}, {'samples': 0}, {'mean_depth': None},
        {'std_depth': -0.1}, {'time': 'now'}, {'event': 'settled'})]
    schema = load_schema('hold_event')
    for text in refused:
        with pytest.raises(ValueError):
            parse_hold_event(text)
        assert errors(json.loads(text), schema), text


def test_controller_status_and_command_result_as_the_nodes_build_them():
    from tether_mpc.nodes import dmc_controller
    solves = {'qp': 3, 'fallback': 0, 'unconstrained': 7}
    status_schema = load_schema('controller_status')
    states = (dmc_controller.RUNNING, NO_DEPTH, dmc_controller.STALE_DEPTH,
              dmc_controller.NO_SETPOINT, dmc_controller.HELD, dmc_controller.CONTESTED)
    assert sorted(status_schema['properties']['state']['enum']) == sorted(states)
    for state in states:
        for heave in (None, 0.12):
            status = controller_status(state, 'dmc', 10, solves, -250.0, 5e-4, False, False,
                                       heave)
            assert errors(status, status_schema) == [], status
    assert errors({**status, 'state': 'asleep'}, status_schema)
    assert errors({**status, 'steps': 1.5}, status_schema)
    assert errors({k: v for k, v in status.items() if k != 'command_hz'}, status_schema)
    result_schema = load_schema('command_result')
    for result in (command_result('trajectory_publisher', 'depth_command', True, '', 1, plan=2),
                   command_result('stepper_pfm', 'winch/stop', True, 'motor stopped until '
                                  'released', 3, holding=['operator stop']),
                   command_result('trajectory_publisher', 'cast_plan', False, 'superseded', 4,
                                  superseded=1),
                   command_result('depth_sensor', 'tare', False, 'no depth yet', 1,
                                  offset=None)):
        assert errors(result, result_schema) == [], result
    assert errors({**result, 'accepted': 'yes'}, result_schema)
    assert errors({**result, 'count': 0}, result_schema)
    assert errors({k: v for k, v in result.items() if k != 'node'}, result_schema)


def test_the_validator_applies_its_keywords_and_refuses_others():
    schema = {'type': 'object', 'required': ['a'], 'properties': {
        'a': {'type': 'integer', 'minimum': 1}, 'b': {'type': ['number', 'null']},
        'c': {'enum': ['x', None]}, 'd': {'type': 'array', 'items': {'type': 'string'}}},
        'dependentRequired': {'b': ['c']},
        'if': {'properties': {'a': {'const': 2}}}, 'then': {'required': ['d']},
        'else': {'properties': {'d': False}}}
    check_schema(schema)
    assert errors({'a': 1}, schema) == []
    assert errors({'a': True}, schema)  # a boolean is no integer
    assert errors({'a': 1.0}, schema)  # written with a fraction: not an integer here
    assert errors({'a': 0}, schema)
    assert errors({}, schema) == ['/: a is required', '/: d is required']  # `if` holds
    assert errors({'a': 1, 'b': None, 'c': None}, schema) == []
    assert errors({'a': 1, 'b': 2.5}, schema) == ['/: c is required with b']
    assert errors({'a': 1, 'b': float('nan'), 'c': 'x'}, schema)  # numbers are finite
    assert errors({'a': 2}, schema) == ['/: d is required']
    assert errors({'a': 2, 'd': ['x', 3]}, schema) == ['/d/1: 3 is not of type string']
    assert errors({'a': 1, 'd': []}, schema) == ['/d: not allowed']
    for unknown in ({'pattern': 'x'}, {'properties': {'a': {'oneOf': []}}}, {'type': 'int'}):
        with pytest.raises(ValueError, match='unsupported keyword|unknown type'):
            check_schema(unknown)


def test_mission_state_through_a_mission_as_the_node_publishes_it():
    schema = load_schema('mission_state')
    states = [mission_state(None, test_mission.T0, 5.0)]
    for mission in (test_mission.mission(), test_mission.mission(count=None)):
        runner, stack = MissionRunner(mission, test_mission.T0 - 100.0), test_mission.FakeStack()
        now = test_mission.T0 - 100.0
        while now <= test_mission.T0 + 1300.0:
            stack.take(now, runner.step(now, stack.inputs()))
            states.append(mission_state(runner, now, stack.steady))
            now += 5.0
            stack.steady += 5.0
        runner.stop()  # the endless one stops after its current cast; the other had ended
        states.append(mission_state(runner, now, stack.steady))
    kinds = {state['state'] for state in states}
    assert {'idle', 'waiting', 'running', 'done'} <= kinds, kinds
    assert any(state.get('current') for state in states)
    assert any(state.get('last') for state in states)
    assert any(state.get('slots') is None for state in states if state['state'] != 'idle')
    for state in states:
        assert errors(json.loads(json.dumps(state)), schema) == [], state
    running = next(state for state in states if state.get('current'))
    assert errors({**running, 'state': 'busy'}, schema)
    assert errors({**running, 'counts': {'done': 1}}, schema)
    assert errors({**running, 'current': {**running['current'], 'attempt': 0}}, schema)
    assert errors({k: v for k, v in running.items() if k != 'next_slot'}, schema)
    assert errors({**states[0], 'utc': 5}, schema)
