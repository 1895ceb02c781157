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

// The stepper board's role: RATE / STOP / PING in, STATE out, the pulses from the timer.

#ifndef TETHER_BOARD_STEPPER_H_
#define TETHER_BOARD_STEPPER_H_

#include <Arduino.h>

namespace stepper {

// Take the commands on `port`; start the outputs and the pulse timer.
void begin(Stream &port);
// Serve the port, the watchdog and the STATE reports; never blocks the pulse timer.
void poll();

}  // namespace stepper

#endif  // TETHER_BOARD_STEPPER_H_
