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
Which node has which settings (:data:`NODE_SETTINGS`), and the settings only a node has.

Each node declares its ROS parameters from the classes listed here for it, in this order; the
offline simulator and the parameter-file tools read the same table. The classes defined here
configure a node's plumbing (serial port, timers, watchdogs, bags), not a core block; the
settings of a core block live beside it (``dmc``, ``plant``, ``safety``, ...).
"""

from dataclasses import dataclass

from .clock_trust import ClockSettings
from .dmc import DmcSettings
from .gain_estimator import GainSettings
from .heave import HeaveSettings
from .mission import MissionSettings
from .ms5837 import DepthSettings
from .plant import PlantSettings
from .restart import RestartSettings
from .safety import SafetySettings
from .sea import ImuSettings
from .sea import SeaSettings
from .settings import DepthEnvelope
from .settings import quote
from .settings import setting
from .settings import Settings
from .settings import SettingsError
from .settings import WinchLimits
from .shore_protocol import NAME_PATTERN
from .supervision import PublisherSettings
from .supervision import SensorCheckSettings
from .supervision import StepperSettings
from .trajectory import TrajectorySettings


@dataclass(frozen=True)
class SerialSettings(Settings):
    """The serial port of a node's board (docs/serial_protocol.md)."""

    port: str = setting('', '', 'Serial device or pyserial URL of the board; empty: no board '
                        '(topics only)')
    baudrate: int = setting(115200, 'baud', 'Serial speed', low=1200, high=4000000)


@dataclass(frozen=True)
class StateSettings(Settings):
    """Where the nodes keep what they must know across a restart (cable out, tare, mission)."""

    state_dir: str = setting(
        '', '', 'Folder of the state files kept across restarts (one per node, written '
        'atomically); empty: nothing is kept, every start is a first start')


@dataclass(frozen=True)
class ControllerSupervision(Settings):
    """When the controller stops trusting its input."""

    depth_timeout: float = setting(
        0.25, 's', 'Depth older than this is stale: command zero speed until it returns',
        low=0.01, high=60.0, runtime=True)
    setpoint_timeout: float = setting(
        0.5, 's', 'A setpoint preview older than this is stale: command zero speed until a new '
        'one comes', low=0.01, high=60.0, runtime=True)


@dataclass(frozen=True)
class PlantNodeSettings(Settings):
    """How the simulated plant node samples and how its motor driver fails safe."""

    sample_period: float = setting(
        0.05, 's', 'Period of the simulated pressure readings (use the control period)',
        low=0.001, high=1.0)
    rate_timeout: float = setting(
        0.5, 's', 'The simulated motor driver stops when no pulse rate has come for this long',
        low=0.01, high=60.0)


@dataclass(frozen=True)
class RecorderSettings(Settings):
    """What the recorder writes, where, and how often it makes the bag safe."""

    output: str = setting(
        '', '', 'Bag folder to create (split cast: the root folder of the day folders), made '
        'absolute against the folder the recorder starts in; empty: '
        '$ROS_HOME/tether_mpc/bags/<YYYYmmdd-HHMMSS> (split cast: $ROS_HOME/tether_mpc/bags; '
        '$ROS_HOME defaults to ~/.ros). The scripts set it under their --out folder')
    storage: str = setting('mcap', '', 'Bag storage', choices=('mcap', 'sqlite3'))
    topics: str = setting(
        '', '', 'Topics to record, separated by spaces or commas, relative to the namespace; '
        'empty: every topic of the stack')
    flush_period: float = setting(
        1.0, 's', 'How often the bag is made readable on disk: a killed recorder loses at most '
        'this much', low=0.05, high=60.0)
    on_failure: str = setting(
        'continue', '', 'When the bag cannot be written (a full disk) the recorder exits with '
        'status 3, the bag kept as its last flush: continue (the winch goes on unrecorded) or '
        'stop (it first sends winch/stop true, the operator-stop latch)',
        choices=('continue', 'stop'))
    split: str = setting(
        'none', '', 'none: one bag, output; cast: one bag per cast, '
        'output/<YYYY-MM-DD>/<HHMMSS>-plan<N>-n<SEQ> (UTC; SEQ orders them), a new bag when '
        'cast_state shows a new plan (a resumed one stays in the bag of its cast), output a '
        'root folder',
        choices=('none', 'cast'))
    cast_tail: float = setting(
        30.0, 's', 'With split cast: how long the bag of a cast goes on after the cast is done; '
        'then nothing is recorded until the next cast', low=0.0, high=86400.0)
    max_total_size: float = setting(
        0.0, 'MB', 'With split cast: bound on the bags under output; at start and after a bag '
        'closes the oldest are deleted first, never the one being written; 0: no bound',
        low=0.0, high=1.0e8)
    min_free_space: float = setting(
        100.0, 'MB', 'With split cast: below this much free space on the disk of output the '
        'bag is closed and nothing is recorded (the winch goes on); 0: no floor',
        low=0.0, high=1.0e8)
    free_space_margin: float = setting(
        50.0, 'MB', 'With split cast: recording starts again, with the next cast, once the free '
        'space is this much above min_free_space', low=0.0, high=1.0e8)


@dataclass(frozen=True)
class PlayerSettings(Settings):
    """What the player replays, and how."""

    bag: str = setting('', '', 'Bag folder to play (required)')
    rate: float = setting(1.0, '', 'Playback speed factor', low=0.01, high=100.0)
    start_offset: float = setting(0.0, 's', 'Skip this much of the bag from its start',
                                  low=0.0, high=1.0e6)
    topics: str = setting(
        '', '', 'Topics to play (as recorded, absolute), separated by spaces or commas; empty: '
        'all')
    remap: str = setting(
        '', '', 'Topic renames FROM:=TO, separated by spaces or commas (TO relative to the '
        'namespace or absolute)')
    loop: bool = setting(False, '', 'Start again at the end')
    start_delay: float = setting(1.0, 's', 'Wait this long before playing (subscribers connect)',
                                 low=0.0, high=60.0)
    wait_for_subscribers: int = setting(
        0, '', 'Before start_delay, wait until every played topic has this many subscribers',
        low=0, high=100)


@dataclass(frozen=True)
class MqttSettings(Settings):
    """How shore_link reaches the MQTT broker ashore: TLS only, one account per buoy."""

    buoy_id: str = setting(
        '', '', "This buoy's name in its MQTT topics tether/<buoy_id>/...; empty: the last "
        "part of the node's namespace")
    mqtt_host: str = setting('127.0.0.1', '', 'Broker host name or address (its TLS '
                             'certificate must name it)')
    mqtt_port: int = setting(8883, '', 'Broker TLS port', low=1, high=65535)
    mqtt_ca_file: str = setting(
        '', '', "CA certificate (PEM) that must have signed the broker's certificate; "
        'required (TLS only)')
    mqtt_username: str = setting('', '', 'MQTT account; empty: buoy_id')
    mqtt_password_file: str = setting(
        '', '', "File holding the account's password (keep it mode 0600); required; the "
        'password is never logged')
    mqtt_keepalive: float = setting(
        30.0, 's', 'MQTT keep-alive: a silent link is found dead after about 1.5 times this',
        low=5.0, high=3600.0)
    reconnect_min: float = setting(
        1.0, 's', 'Wait before the first reconnect attempt; doubles after each failure',
        low=0.1, high=60.0)
    reconnect_max: float = setting(
        30.0, 's', 'Longest wait between reconnect attempts', low=0.1, high=3600.0)

    def check(self):
        if self.reconnect_min > self.reconnect_max:
            raise SettingsError(f'reconnect_min ({self.reconnect_min} s) must not exceed '
                                f'reconnect_max ({self.reconnect_max} s)')
        for name in ('buoy_id', 'mqtt_username'):
            value = getattr(self, name)
            if value and not NAME_PATTERN.match(value):
                raise SettingsError(f'{name}: {quote(value)} is not a name: 1 to 64 letters, '
                                    'digits, _ . -, starting with a letter or digit')


@dataclass(frozen=True)
class ShoreLinkSettings(Settings):
    """What shore_link sends ashore, what commands it takes, and its outbox."""

    telemetry_period: float = setting(
        5.0, 's', 'Period of the telemetry summary (about 170 bytes each: 5 s is about 3 MB '
        'a day)', low=0.1, high=3600.0, runtime=True)
    command_window: float = setting(
        30.0, 's', "A command whose timestamp is further than this from the buoy's UTC clock "
        'is refused as stale', low=1.0, high=3600.0, runtime=True)
    command_max_bytes: int = setting(
        16384, 'bytes', 'Largest command payload taken (a cast plan inline)', low=1024,
        high=65536)
    reply_timeout: float = setting(
        10.0, 's', "How long a command waits for its node's answer on command_result before "
        'the reply says none came', low=0.5, high=120.0, runtime=True)
    outbox_path: str = setting(
        '', '', 'SQLite file of the store-and-forward outbox; empty: '
        '$ROS_HOME/tether_mpc/shore_<buoy_id>.sqlite3 ($ROS_HOME defaults to ~/.ros)')
    outbox_capacity: int = setting(
        100000, 'messages', 'Most messages kept while the broker cannot be reached; past it the '
        'oldest are dropped, and counted', low=10, high=10000000)


# What the Foxglove bridge serves by default: what a person watching the winch wants to see.
FOXGLOVE_TOPICS = ('depth depth_setpoint winch/pulse_rate winch/cable_out cast_state '
                   'controller_status winch/safety mission_state hold_event')


@dataclass(frozen=True)
class FoxgloveSettings(Settings):
    """Where the optional Foxglove bridge listens, and which of the stack's topics it serves."""

    foxglove_host: str = setting(
        '127.0.0.1', '', 'Address the Foxglove WebSocket server listens on; another than '
        'loopback puts the live topics on that network (no login: the protocol has none)')
    foxglove_port: int = setting(8765, '', "Its TCP port (Foxglove's default 8765); 0: any "
                                 'free one, logged', low=0, high=65535)
    foxglove_topics: str = setting(
        FOXGLOVE_TOPICS, '', 'Topics served, relative to the namespace, separated by spaces '
        'or commas: Float64 and String (JSON) topics of the stack')


# The settings classes each node declares as parameters, in declaration order. The winch limits
# are shared (the /** section); sim_plant's DepthSettings describe the simulated water.
NODE_SETTINGS = {
    'depth_sensor': (DepthSettings, SensorCheckSettings, SerialSettings, StateSettings),
    'trajectory_publisher': (TrajectorySettings, PublisherSettings, DepthEnvelope, WinchLimits,
                             StateSettings, RestartSettings),
    'dmc_controller': (DmcSettings, GainSettings, HeaveSettings, ControllerSupervision,
                       DepthEnvelope, WinchLimits),
    'stepper_pfm': (StepperSettings, SafetySettings, SerialSettings, DepthEnvelope,
                    WinchLimits, StateSettings),
    'sim_plant': (PlantSettings, SeaSettings, ImuSettings, PlantNodeSettings, DepthSettings,
                  WinchLimits),
    'recorder': (RecorderSettings, ClockSettings),
    'player': (PlayerSettings,),
    'shore_link': (MqttSettings, ShoreLinkSettings, DepthEnvelope, WinchLimits,
                   TrajectorySettings),
    'mission': (MissionSettings, DepthEnvelope, WinchLimits, TrajectorySettings, StateSettings,
                ClockSettings),
    'foxglove_bridge': (FoxgloveSettings,),
}
# The settings several nodes share: a parameter file holds them once, in its /** section.
SHARED_SETTINGS = (WinchLimits, DepthEnvelope, StateSettings, ClockSettings)
