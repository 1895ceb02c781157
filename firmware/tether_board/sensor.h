// Copyright 2026 The tether_mpc authors
//
// Licensed under the Apache License, Version 2.0 (the "License");
// you may not use this file except in compliance with the License.
// You may obtain a copy of the License at
//
//     http://www.apache.org/licenses/LICENSE-2.0
//
// Unless required by applicable law or agreed to in writing, software
// distributed under the License is distributed on an "AS IS" BASIS,
// WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
// See the License for the specific language governing permissions and
// limitations under the License.

// The sensor board's role: the MS5837-30BA on I2C, read without blocking; PT or RAW out.

#ifndef TETHER_BOARD_SENSOR_H_
#define TETHER_BOARD_SENSOR_H_

#include <Arduino.h>

namespace sensor {

// Serve the host on `port`; the sensor on the board's I2C bus (Wire).
void begin(Stream &port);
// One step of the conversion cycle and the port; returns at once (short I2C transfers only).
void poll();

}  // namespace sensor

#endif  // TETHER_BOARD_SENSOR_H_
