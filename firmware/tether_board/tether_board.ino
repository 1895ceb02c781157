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

// tether_board: the bench's stepper board and/or MS5837 sensor board, speaking TM1
// (docs/serial_protocol.md). The role is chosen at build time (config.h, or -DTETHER_ROLE_*
// from the Makefile): both roles run on a Mega 2560, the stepper on Serial and the sensor on
// Serial1.

#include <Arduino.h>
#include <Wire.h>

#include "config.h"
#include "sensor.h"
#include "stepper.h"

void setup() {
#if defined(TETHER_ROLE_BOTH)
  Serial.begin(TETHER_BAUD);
  Serial1.begin(TETHER_BAUD);
  stepper::begin(Serial);
  sensor::begin(Serial1);
#elif defined(TETHER_HAS_STEPPER)
  Serial.begin(TETHER_BAUD);
  stepper::begin(Serial);
#else
  Serial.begin(TETHER_BAUD);
  sensor::begin(Serial);
#endif
}

void loop() {
#if defined(TETHER_HAS_STEPPER)
  stepper::poll();
#endif
#if defined(TETHER_HAS_SENSOR)
  sensor::poll();
#endif
}
