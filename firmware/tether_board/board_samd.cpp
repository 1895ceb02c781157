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

// The Arduino MKR NB 1500 (SAMD21) side of board.h: STEP on D2, DIR on D3, ENA on D4 (3.3 V:
// see the README on driving a TB6600 from it); the pulse timer is TC3, counting at
// 48 MHz / 16 = 3 MHz, its compare 0 interrupt scheduled at absolute times.
// Compiled and linked once by hand (see the README), never run on a board, and not built by
// the tests (they have no SAMD toolchain): build it with arduino-cli before a bench run.

#if defined(ARDUINO_ARCH_SAMD)

#include <Arduino.h>

#include "board.h"

namespace {

const uint8_t kStepPin = 2;
const uint8_t kDirPin = 3;
const uint8_t kEnaPin = 4;              // high: the TB6600's ENA opto lit, motor current off
const uint16_t kMaxChunk = 30000;       // ticks of one compare (a long wait is split)
const uint16_t kMargin = 96;            // a compare closer than this to now is moved to it

uint32_t (*g_handler)() = 0;
volatile uint32_t g_remaining = 0;

inline PortGroup *group(uint8_t pin) { return &PORT->Group[g_APinDescription[pin].ulPort]; }
inline uint32_t pin_mask(uint8_t pin) { return 1UL << g_APinDescription[pin].ulPin; }

inline void tc_sync() {
  while (TC3->COUNT16.STATUS.bit.SYNCBUSY) {
  }
}

uint16_t tc_count() {
  TC3->COUNT16.READREQ.reg = TC_READREQ_RREQ | TC_READREQ_ADDR(0x10);
  tc_sync();
  return TC3->COUNT16.COUNT.reg;
}

}  // namespace

namespace board {

void begin_outputs() {
  pinMode(kEnaPin, OUTPUT);
  digitalWrite(kEnaPin, HIGH);  // released
  pinMode(kStepPin, OUTPUT);
  digitalWrite(kStepPin, LOW);
  pinMode(kDirPin, OUTPUT);
  digitalWrite(kDirPin, LOW);
}

void set_enabled(bool enabled) {
  if (enabled) {
    group(kEnaPin)->OUTCLR.reg = pin_mask(kEnaPin);
  } else {
    group(kEnaPin)->OUTSET.reg = pin_mask(kEnaPin);
  }
}

void set_dir(bool forward) {
  if (forward) {
    group(kDirPin)->OUTSET.reg = pin_mask(kDirPin);
  } else {
    group(kDirPin)->OUTCLR.reg = pin_mask(kDirPin);
  }
}

void step_pulse() {
  group(kStepPin)->OUTSET.reg = pin_mask(kStepPin);
  delayMicroseconds(3);
  group(kStepPin)->OUTCLR.reg = pin_mask(kStepPin);
}

void begin_timer(uint32_t (*handler)()) {
  g_handler = handler;
  GCLK->CLKCTRL.reg = GCLK_CLKCTRL_CLKEN | GCLK_CLKCTRL_GEN_GCLK0 | GCLK_CLKCTRL_ID_TCC2_TC3;
  while (GCLK->STATUS.bit.SYNCBUSY) {
  }
  TC3->COUNT16.CTRLA.reg &= ~TC_CTRLA_ENABLE;
  tc_sync();
  TC3->COUNT16.CTRLA.reg = TC_CTRLA_MODE_COUNT16 | TC_CTRLA_WAVEGEN_NFRQ |
                           TC_CTRLA_PRESCALER_DIV16;  // free-running, 3 MHz
  tc_sync();
  TC3->COUNT16.CC[0].reg = 1000;
  tc_sync();
  TC3->COUNT16.INTFLAG.reg = TC_INTFLAG_MC0;
  TC3->COUNT16.INTENSET.reg = TC_INTENSET_MC0;
  NVIC_SetPriority(TC3_IRQn, 0);  // above the serial ports and I2C
  NVIC_EnableIRQ(TC3_IRQn);
  TC3->COUNT16.CTRLA.reg |= TC_CTRLA_ENABLE;
  tc_sync();
}

void lock() { noInterrupts(); }
void unlock() { interrupts(); }

}  // namespace board

extern "C" void TC3_Handler(void) {
  TC3->COUNT16.INTFLAG.reg = TC_INTFLAG_MC0;
  uint32_t wait = g_remaining ? g_remaining : g_handler();
  if (wait > kMaxChunk) {
    g_remaining = wait - kMaxChunk;
    wait = kMaxChunk;
  } else {
    g_remaining = 0;
  }
  uint16_t next = static_cast<uint16_t>(TC3->COUNT16.CC[0].reg + wait);
  uint16_t now = tc_count();
  if (static_cast<int16_t>(next - now) < static_cast<int16_t>(kMargin)) next = now + kMargin;
  TC3->COUNT16.CC[0].reg = next;
  tc_sync();
}

#endif  // ARDUINO_ARCH_SAMD
