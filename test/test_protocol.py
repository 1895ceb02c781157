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

"""The serial line protocol: encoding, decoding, refusals and line splitting (no ports)."""

import math
from pathlib import Path
import re

import pytest
from tether_mpc.core.ms5837 import compensate
from tether_mpc.core.ms5837 import crc4
from tether_mpc.core.protocol import checksum
from tether_mpc.core.protocol import decode
from tether_mpc.core.protocol import encode
from tether_mpc.core.protocol import LineSplitter
from tether_mpc.core.protocol import MAX_LINE
from tether_mpc.core.protocol import MAX_SEQ
from tether_mpc.core.protocol import numbers
from tether_mpc.core.protocol import ProtocolError


def test_lines_round_trip_with_sequence_and_checksum():
    line = encode(7, 'RATE', -512.5)
    assert line == b'TM1,7,RATE,-512.5*' + line[-3:-1] + b'\n'
    message = decode(line)
    assert (message.seq, message.verb, numbers(message, 1)) == (7, 'RATE', [-512.5])


@pytest.mark.parametrize('line, reason', [
    (b'TM1,7,RATE,500*00', 'bad checksum'),
    (b'TM1,7,RATE,5', 'no checksum'),                       # truncated
    (b'TM1,7,RA\xffTE,500*11', 'not ASCII'),                 # garbled
    (b'TM1,7,RATE,500*G1', 'garbled checksum'),
    (b'TM2,7,RATE,500*%02X' % checksum('TM2,7,RATE,500'), 'version'),
    (b'TM1,x,RATE*%02X' % checksum('TM1,x,RATE'), 'malformed'),
    (b'A' * (MAX_LINE + 1), 'too long'),
    (b'TM1,28,RATE,600*3a', 'garbled checksum'),             # lower case: the spec forbids it
    (b'TM1,1,PING*+9', 'garbled checksum'),                 # int(, 16) would take it
    (b'TM1,999999999999,PING*%02X' % checksum('TM1,999999999999,PING'), 'out of range'),
    (b'TM1,65536,PING*%02X' % checksum('TM1,65536,PING'), 'out of range'),
    (b'TM1,000001,PING*%02X' % checksum('TM1,000001,PING'), 'out of range'),  # 6 digits
])
def test_bad_lines_are_refused_with_the_reason(line, reason):
    with pytest.raises(ProtocolError, match=reason):
        decode(line)


def test_the_refused_checksum_is_right_but_lower_case_and_the_last_sequence_is_taken():
    assert b'%02X' % checksum('TM1,28,RATE,600') == b'3A'  # so only its case is wrong
    assert decode(b'TM1,28,RATE,600*3A').verb == 'RATE'
    assert decode(encode(MAX_SEQ, 'PING')).seq == MAX_SEQ
    assert decode(encode(MAX_SEQ + 1, 'PING')).seq == 0  # a sender wraps


def test_a_field_that_does_not_parse_is_refused():
    with pytest.raises(ProtocolError, match='do not parse'):
        numbers(decode(encode(1, 'RATE', 'fast')), 1)
    with pytest.raises(ProtocolError, match='needs 1 field'):
        numbers(decode(encode(1, 'RATE')), 1)


def test_the_splitter_keeps_partial_lines_and_drops_endless_ones():
    splitter = LineSplitter()
    assert splitter.feed(b'TM1,1,PI') == []
    assert splitter.feed(b'NG*00\nTM1') == [b'TM1,1,PING*00']
    splitter.feed(b'x' * (3 * MAX_LINE))
    assert splitter.dropped == 1


VECTORS = Path(__file__).resolve().parents[1] / 'firmware' / 'protocol_vectors.txt'


def _vectors():
    """Return the shared vectors (the firmware's host test reads the same file) as params."""
    rows = []
    for number, text in enumerate(VECTORS.read_text(encoding='ascii').splitlines(), 1):
        if text and not text.startswith('#'):
            rows.append(pytest.param(*(text.split('\t') + [''])[:4], id=f'line{number}'))
    return rows


def _unescape(text):
    """Return the bytes of a vector's input (a backslash, x and two hex digits: that byte)."""
    return re.sub(rb'\\x([0-9a-fA-F]{2})', lambda m: bytes([int(m[1], 16)]),
                  text.encode('ascii'))


def _same_number(a, b):
    return (math.isnan(a) and math.isnan(b)) or a == b


@pytest.mark.parametrize('kind, given, result, detail', _vectors())
def test_the_shared_vectors_hold_for_the_python_side(kind, given, result, detail):
    if kind == 'decode':
        if result == 'ok':
            message = decode(_unescape(given))
            assert ','.join([str(message.seq), message.verb, *message.fields]) == detail
        else:
            with pytest.raises(ProtocolError, match=re.escape(detail)):
                decode(_unescape(given))
    elif kind in ('number', 'integer'):
        message = decode(encode(1, 'X', given))
        converter = int if kind == 'integer' else float
        if result == 'ok':
            assert _same_number(numbers(message, 1, converter)[0], float(detail))
        else:
            with pytest.raises(ProtocolError, match='do not parse'):
                numbers(message, 1, converter)
    elif kind == 'encode':
        seq, verb, *fields = given.split(',')
        if result == 'too long':
            with pytest.raises(ProtocolError, match='too long'):
                encode(int(seq), verb, *fields)
        else:
            assert encode(int(seq), verb, *fields) == result.encode('ascii') + b'\n'
    elif kind == 'crc4':
        assert crc4([int(w) for w in given.split(',')]) == int(result)
    elif kind == 'compensate':
        d1, d2, *prom = (int(w) for w in given.split(','))
        pa, centi, pa_first, centi_first = (int(v) for v in result.split(','))
        assert compensate(d1, d2, prom) == (pa, centi / 100.0)
        assert compensate(d1, d2, prom, second_order=False) == (pa_first, centi_first / 100.0)
    else:
        pytest.fail(f'unknown vector kind {kind!r}')
