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

// The Arduino Mega 2560 (ATmega2560) side of board.h: STEP on D22 (PA0), DIR on D23 (PA1),
// ENA on D24 (PA2); the pulse timer is Timer1, free-running at 16 MHz / 8, its compare A
// interrupt scheduled at absolute times (so the intervals do not drift with the latency).

#if defined(ARDUINO_ARCH_AVR)

#include <Arduino.h>

#include "board.h"

namespace {

const uint8_t kStep = _BV(0);
const uint8_t kDir = _BV(1);
const uint8_t kEna = _BV(2);            // high: the TB6600's ENA opto lit, motor current off
const uint16_t kMaxChunk = 30000;       // ticks of one compare (a long wait is split)
const uint16_t kMargin = 64;            // a compare closer than this to now is moved to it

uint32_t (*g_handler)() = 0;
volatile uint32_t g_remaining = 0;

}  // namespace

namespace board {

void begin_outputs() {
  PORTA |= kEna;                // released before it is an output
  PORTA &= ~(kStep | kDir);
  DDRA |= kStep | kDir | kEna;
}

void set_enabled(bool enabled) {
  uint8_t status = SREG;
  cli();
  if (enabled) {
    PORTA &= ~kEna;
  } else {
    PORTA |= kEna;
  }
  SREG = status;
}

void set_dir(bool forward) {
  if (forward) {
    PORTA |= kDir;
  } else {
    PORTA &= ~kDir;
  }
}

void step_pulse() {
  PORTA |= kStep;
  __builtin_avr_delay_cycles(48);  // 3 us high
  PORTA &= ~kStep;
}

void begin_timer(uint32_t (*handler)()) {
  uint8_t status = SREG;
  cli();
  g_handler = handler;
  TCCR1A = 0;
  TCCR1B = _BV(CS11);           // normal mode, clk / 8
  OCR1A = TCNT1 + 1000;
  TIFR1 = _BV(OCF1A);
  TIMSK1 |= _BV(OCIE1A);
  SREG = status;
}

void lock() { noInterrupts(); }
void unlock() { interrupts(); }

}  // namespace board

ISR(TIMER1_COMPA_vect) {
  uint32_t wait = g_remaining ? g_remaining : g_handler();
  if (wait > kMaxChunk) {
    g_remaining = wait - kMaxChunk;
    wait = kMaxChunk;
  } else {
    g_remaining = 0;
  }
  uint16_t next = OCR1A + static_cast<uint16_t>(wait);
  uint16_t now = TCNT1;
  if (static_cast<int16_t>(next - now) < static_cast<int16_t>(kMargin)) next = now + kMargin;
  OCR1A = next;
}

#endif  // ARDUINO_ARCH_AVR
