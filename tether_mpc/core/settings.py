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
Validated, frozen settings shared by the core and the ROS parameter layer.

Each tunable is declared once, as a dataclass field made by :func:`setting`, with its unit,
description, range and whether it may change while running. The core validates against it
(raising :class:`SettingsError`), the offline simulator reads parameter files through it, and
the nodes turn the same metadata into ROS parameter descriptors.
"""

from dataclasses import dataclass
from dataclasses import field
from dataclasses import fields
from dataclasses import replace
import math
import reprlib

# Characters of a value an error message quotes: a refusal stays one short line, however large
# the value (a 330-digit number, a nest of YAML aliases).
QUOTE_LIMIT = 60
_QUOTER = reprlib.Repr()
_QUOTER.maxlevel = 3
_QUOTER.maxlist = _QUOTER.maxtuple = _QUOTER.maxdict = _QUOTER.maxset = 4
_QUOTER.maxstring = _QUOTER.maxother = QUOTE_LIMIT
_QUOTER.maxlong = 24


class SettingsError(ValueError):
    """A setting has a value outside what it allows."""


def shorten(text, limit=QUOTE_LIMIT):
    """Return ``text`` on one line, cut to at most ``limit`` characters (marked with ...)."""
    text = ' '.join(str(text).split())
    return text if len(text) <= limit else text[:limit - 3] + '...'


def quote(value, limit=QUOTE_LIMIT):
    """
    Return a short ``repr`` of ``value`` for an error message.

    The work and the text are bounded (nested and long values are elided), so that quoting a
    hostile value can neither flood a log nor take long.
    """
    try:
        text = _QUOTER.repr(value)
    except ValueError:  # an integer too long for Python to print
        text = f'<{type(value).__name__}>'
    return shorten(text, limit)


def name_list(names, limit=8):
    """Return ``names`` joined by commas, each shortened, at most ``limit`` of them."""
    names = list(names)
    shown = ', '.join(shorten(name, 40) for name in names[:limit])
    return shown + (f', ... ({len(names) - limit} more)' if len(names) > limit else '')


@dataclass(frozen=True)
class Spec:
    """What one setting means and allows."""

    unit: str
    description: str
    low: float = None
    high: float = None
    choices: tuple = ()
    runtime: bool = False  # True: safe to change while the node runs

    def describe(self):
        """Return the description with unit and range, as a ROS parameter shows it."""
        text = self.description
        if self.unit:
            text += f' [{self.unit}]'
        if self.choices:
            text += ' (one of: ' + ', '.join(self.choices) + ')'
        elif self.low is not None and self.high is not None:
            text += f' (range {self.low:g} .. {self.high:g})'
        elif self.low is not None:
            text += f' (at least {self.low:g})'
        elif self.high is not None:
            text += f' (at most {self.high:g})'
        return text


def setting(default, unit, description, low=None, high=None, choices=(), runtime=False):
    """
    Declare one setting as a dataclass field.

    Parameters
    ----------
    default : float, int, bool, str or tuple of float
        Default value; its type is the setting's type (a tuple means an array of floats).
    unit : str
        Unit shown to the user, '' for dimensionless.
    description : str
        What the setting does, in one sentence.
    low, high : float, optional
        Inclusive range of the value (of every element, for arrays).
    choices : tuple of str, optional
        Allowed values of a string setting.
    runtime : bool, optional
        Whether the setting may be changed while the node runs.

    """
    spec = Spec(unit, description, low, high, tuple(choices), runtime)
    return field(default=default, metadata={'spec': spec})


def finite_number(name, value, error=None):
    """
    Return ``value`` as a finite float, or raise ``error`` (SettingsError) naming ``name``.

    Booleans are refused although Python counts them as numbers.
    """
    error = error or SettingsError
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise error(f'{name}: expected a number, got {quote(value)}')
    try:
        number = float(value)
    except OverflowError:  # an integer beyond the float range
        raise error(f'{name}: {quote(value)} is too large a number') from None
    if not math.isfinite(number):
        raise error(f'{name}: must be finite, got {quote(value)}')
    return number


def _coerce(name, value, default):
    """Convert ``value`` to the type of ``default`` or raise SettingsError."""
    if isinstance(default, bool):
        if isinstance(value, bool):
            return value
        raise SettingsError(f'{name}: expected true or false, got {quote(value)}')
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                return int(value)
            raise SettingsError(f'{name}: expected a whole number, got {quote(value)}')
        return value
    if isinstance(default, float):
        return finite_number(name, value)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise SettingsError(f'{name}: expected text, got {quote(value)}')
        return value
    if isinstance(default, tuple):
        if isinstance(value, (str, bytes)) or not hasattr(value, '__iter__'):
            raise SettingsError(f'{name}: expected a list of numbers, got {quote(value)}')
        return tuple(_coerce(f'{name}[{i}]', v, 0.0) for i, v in enumerate(value))
    raise TypeError(f'{name}: unsupported setting type {type(default).__name__}')


def _check_range(name, value, spec):
    if spec.choices and value not in spec.choices:
        raise SettingsError(
            f'{name}: {quote(value)} is not one of {", ".join(spec.choices)}')
    values = value if isinstance(value, tuple) else (value,)
    unit = f' {spec.unit}' if spec.unit else ''
    for v in values:
        if isinstance(v, (bool, str)):
            continue
        if spec.low is not None and v < spec.low:
            raise SettingsError(f'{name}: {quote(v)}{unit} is below the minimum {spec.low}')
        if spec.high is not None and v > spec.high:
            raise SettingsError(f'{name}: {quote(v)}{unit} is above the maximum {spec.high}')


class Settings:
    """
    Mixin for frozen dataclasses whose fields are made by :func:`setting`.

    Subclasses may override :meth:`check` for rules that join several fields.
    """

    def __post_init__(self):
        for f in fields(self):
            if 'spec' in f.metadata:
                object.__setattr__(self, f.name, self.check_value(f.name, getattr(self, f.name)))
        self.check()

    def check(self):
        """Check rules that join several fields; raise SettingsError."""

    @classmethod
    def specs(cls):
        """Return ``{name: (default, Spec)}`` for every setting of the class."""
        return {f.name: (f.default, f.metadata['spec'])
                for f in fields(cls) if 'spec' in f.metadata}

    @classmethod
    def check_value(cls, name, value):
        """Return ``value`` converted for setting ``name``, or raise SettingsError (its range)."""
        default, spec = cls.specs()[name]
        value = _coerce(name, value, default)
        _check_range(name, value, spec)
        return value

    @classmethod
    def from_mapping(cls, values, strict=True):
        """
        Build from a mapping of setting names to values.

        Parameters
        ----------
        values : dict
            Setting values; missing ones take their defaults.
        strict : bool
            If True, a name the class does not know is an error.

        """
        known = cls.specs()
        unknown = sorted(set(values) - set(known), key=str)
        if strict and unknown:
            raise SettingsError(
                f'unknown setting(s) for {cls.__name__}: {name_list(unknown)}')
        return cls(**{k: v for k, v in values.items() if k in known})

    def replaced(self, **changes):
        """Return a copy with some settings changed, validated again."""
        return replace(self, **changes)


@dataclass(frozen=True)
class WinchLimits(Settings):
    """
    The winch's motor limits and its nominal depth per pulse.

    Shared by the controller (constraints, speed command), the stepper driver (enforcement,
    speed-to-pulse conversion) and the trajectory planner (speed and acceleration of moves).
    """

    max_pulse_rate: float = setting(
        1500.0, 'Hz', 'Largest step pulse rate either way; faster makes the motor malfunction',
        low=1.0, high=20000.0)
    max_pulse_accel: float = setting(
        6000.0, 'Hz/s', 'Largest change of pulse rate per second (motor acceleration)',
        low=1.0, high=1.0e6)
    depth_per_pulse: float = setting(
        0.5e-3, 'm/pulse',
        'Nominal payload travel per step pulse (paper Eq. 15: 0.5e-3, Eq. 16: 0.1e-3); '
        'converts speed commands to pulse rates',
        low=1.0e-7, high=0.1)

    @property
    def max_speed(self):
        """Largest payload speed the motor can give, m/s."""
        return self.max_pulse_rate * self.depth_per_pulse

    @property
    def max_accel(self):
        """Largest payload acceleration the motor can give, m/s^2."""
        return self.max_pulse_accel * self.depth_per_pulse


@dataclass(frozen=True)
class DepthEnvelope(Settings):
    """
    The depths the payload may be taken to, shared by the planner and the safety layer.

    The trajectory publisher refuses setpoints outside 0 .. ``max_depth``; the stepper's safety
    layer refuses to reel in above ``surface_margin`` or pay out below ``max_depth``.
    """

    max_depth: float = setting(
        10.0, 'm', 'Deepest the payload may go (cable length, site depth)', low=0.0,
        high=11000.0)
    surface_margin: float = setting(
        0.0, 'm', 'Shallowest depth the winch may reel the payload in to', low=-1.0,
        high=100.0)

    def check(self):
        if self.surface_margin >= self.max_depth:
            raise SettingsError(f'surface_margin ({self.surface_margin} m) must be less than '
                                f'max_depth ({self.max_depth} m): the shallowest depth the '
                                'winch may reel in to lies above the deepest')
