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

// Build-time settings of the board: its role, the pins, the limits (the nodes' defaults).

#ifndef TETHER_BOARD_CONFIG_H_
#define TETHER_BOARD_CONFIG_H_

// The role: TETHER_ROLE_STEPPER, TETHER_ROLE_SENSOR or TETHER_ROLE_BOTH (the stepper on the
// first serial port, the sensor on the second, as on a Mega's Serial and Serial1).
#if !defined(TETHER_ROLE_STEPPER) && !defined(TETHER_ROLE_SENSOR) && !defined(TETHER_ROLE_BOTH)
#define TETHER_ROLE_BOTH 1
#endif
#if defined(TETHER_ROLE_BOTH)
#define TETHER_HAS_STEPPER 1
#define TETHER_HAS_SENSOR 1
#elif defined(TETHER_ROLE_STEPPER)
#define TETHER_HAS_STEPPER 1
#else
#define TETHER_HAS_SENSOR 1
#endif

#define TETHER_BAUD 115200

// Stepper: the nodes' defaults (WinchLimits.max_pulse_rate, max_pulse_accel).
#define TETHER_MAX_RATE_HZ 1500
#define TETHER_ACCEL_HZ_PER_S 6000
#define TETHER_START_HZ 100         // a move starts from rest (and stops) at most this fast
#define TETHER_WATCHDOG_MS 500      // no valid line for this long: ramp to 0, WDOG
#define TETHER_STATE_MS 100         // unsolicited STATE period
#define TETHER_DIR_SETUP_US 20      // DIR before the next pulse (TB6600: at least 5 us)
#define TETHER_ENA_SETUP_US 20      // ENA before DIR and the first pulse (TB6600: 5 us)

// Sensor.
#define TETHER_SENSOR_RETRY_MS 1000  // a sensor that does not answer: ERR, and again after this
#define TETHER_D1_PER_D2 10          // pressure conversions per temperature conversion
#define TETHER_SENSOR_PERIOD_US 50000UL  // one reading each 50 ms (the nodes' sample period)

#endif  // TETHER_BOARD_CONFIG_H_
