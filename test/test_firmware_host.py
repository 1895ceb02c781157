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

"""The firmware's plain C++ (protocol, MS5837 arithmetic, pulse ramp), built by g++ here."""

from pathlib import Path
import shutil
import subprocess

import pytest

FIRMWARE = Path(__file__).resolve().parents[1] / 'firmware'


def test_the_firmware_protocol_and_arithmetic_pass_the_shared_vectors(tmp_path):
    compiler = shutil.which('g++')
    if compiler is None:
        pytest.skip('no g++ on this machine: the host test of the firmware cannot be built')
    binary = tmp_path / 'test_host'
    sketch = FIRMWARE / 'tether_board'
    subprocess.run([compiler, '-std=c++11', '-Wall', '-Wextra', '-O1',
                    f'-I{sketch}', '-o', str(binary),
                    str(FIRMWARE / 'host_test' / 'test_host.cpp'), str(sketch / 'tm1.cpp'),
                    str(sketch / 'ms5837.cpp')],
                   check=True, capture_output=True, text=True)
    run = subprocess.run([str(binary), str(FIRMWARE / 'protocol_vectors.txt')],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stdout + run.stderr
    vectors = sum(1 for line in (FIRMWARE / 'protocol_vectors.txt').read_text().splitlines()
                  if line and not line.startswith('#'))
    assert f'{vectors} vectors' in run.stdout and ', 0 failed' in run.stdout
