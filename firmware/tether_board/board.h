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

// The board-specific parts, one small interface per board: the step/dir/enable outputs and
// the pulse timer. board_avr.cpp (Mega 2560) and board_samd.cpp (MKR NB 1500) implement it.

#ifndef TETHER_BOARD_BOARD_H_
#define TETHER_BOARD_BOARD_H_

#include <stdint.h>

namespace board {

// Timer ticks per second of the pulse timer.
#if defined(ARDUINO_ARCH_SAMD)
const uint32_t kTickHz = 3000000UL;   // 48 MHz / 16
#else
const uint32_t kTickHz = 2000000UL;   // 16 MHz / 8
#endif

// STEP, DIR and ENA as outputs, the driver released.
void begin_outputs();
// ENA: true energises the driver (the TB6600's ENA input not driven), false releases it.
void set_enabled(bool enabled);
void set_dir(bool forward);
// One STEP pulse (at least 2.5 us high, as the TB6600 needs); called in the timer interrupt.
void step_pulse();
// Start the pulse timer: it calls `handler()` in interrupt context, which returns the ticks
// to wait until it is called again (any number: the board splits long waits).
void begin_timer(uint32_t (*handler)());
// Disable / enable the pulse timer's interrupt around shared data.
void lock();
void unlock();

}  // namespace board

#endif  // TETHER_BOARD_BOARD_H_
