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

#include "stepper.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "board.h"
#include "config.h"
#include "pulser.h"
#include "reply.h"
#include "tm1.h"

namespace stepper {

namespace {

typedef Pulser<board::kTickHz, TETHER_ACCEL_HZ_PER_S, TETHER_START_HZ,
               static_cast<uint32_t>(TETHER_DIR_SETUP_US * (board::kTickHz / 1000000UL))>
    BoardPulser;

BoardPulser g_pulser;
Stream *g_port = 0;
tm1::Sequence g_sequence;
tm1::LineAssembler g_assembler;
bool g_enabled = false;
bool g_watchdog = false;     // the WDOG flag
uint32_t g_valid_at = 0;     // ms of the last valid command
uint32_t g_reported_at = 0;

uint32_t on_timer() {
  // The pulse first, so that its edge keeps the compare's time (next() counts it).
  if (g_pulser.pulse_due()) board::step_pulse();
  PulseEvent event = g_pulser.next();
  if (event.set_dir) board::set_dir(event.forward);
  return event.wait;
}

// "-512.5" from -512500 mHz.
void format_rate(char *out, size_t size, int32_t mhz) {
  uint32_t magnitude = mhz < 0 ? -mhz : mhz;
  int n = snprintf(out, size, "%s%lu", mhz < 0 ? "-" : "",
                   static_cast<unsigned long>(magnitude / 1000));
  uint32_t milli = magnitude % 1000;
  if (milli) {
    char digits[5];
    snprintf(digits, sizeof(digits), ".%03lu", static_cast<unsigned long>(milli));
    for (int i = 3; digits[i] == '0'; --i) digits[i] = 0;
    snprintf(out + n, size - n, "%s", digits);
  }
}

void report() {
  board::lock();
  int32_t rate = g_pulser.rate();
  int32_t steps = g_pulser.steps();
  board::unlock();
  char fields[48];
  format_rate(fields, sizeof(fields), rate);
  size_t n = strlen(fields);
  snprintf(fields + n, sizeof(fields) - n, ",%ld,%s", static_cast<long>(steps),
           g_watchdog ? "WDOG" : "OK");
  send_line(*g_port, g_sequence, "STATE", fields);
  g_reported_at = millis();
}

void enable() {
  if (!g_enabled) {
    board::set_enabled(true);
    g_enabled = true;
    delayMicroseconds(TETHER_ENA_SETUP_US);  // ENA ahead of DIR and the first pulse
  }
}

bool handle(const tm1::Message &message, char *reason) {
  if (tm1::is_verb(message, "RATE")) {
    double hz;
    if (!tm1::numbers(message, 1, &hz, reason)) return false;
    if (isnan(hz) || isinf(hz)) {
      strcpy(reason, "RATE must be finite");
      return false;
    }
    const double limit = TETHER_MAX_RATE_HZ;
    hz = hz > limit ? limit : (hz < -limit ? -limit : hz);
    int32_t mhz = static_cast<int32_t>(lround(hz * 1000.0));
    if (mhz != 0) enable();
    board::lock();
    g_pulser.set_target(mhz);
    board::unlock();
  } else if (tm1::is_verb(message, "STOP")) {
    board::lock();
    g_pulser.stop();
    board::unlock();
    board::set_enabled(false);
    g_enabled = false;
  } else if (!tm1::is_verb(message, "PING")) {
    char verb[24];
    size_t n = message.verb_len < sizeof(verb) - 1 ? message.verb_len : sizeof(verb) - 1;
    memcpy(verb, message.verb, n);
    verb[n] = 0;
    snprintf(reason, tm1::kReasonSize, "unknown command %s", verb);
    return false;
  }
  g_valid_at = millis();
  g_watchdog = false;
  report();
  return true;
}

}  // namespace

void begin(Stream &port) {
  g_port = &port;
  board::begin_outputs();
  board::begin_timer(on_timer);
  g_valid_at = g_reported_at = millis();
}

void poll() {
  serve_port(*g_port, g_sequence, g_assembler, handle);
  uint32_t now = millis();
  if (!g_watchdog && now - g_valid_at > TETHER_WATCHDOG_MS) {
    board::lock();
    bool moving = g_pulser.target() != 0 || g_pulser.rate() != 0;
    if (moving) g_pulser.set_target(0);  // ramp down; the driver stays energised (holds)
    board::unlock();
    if (moving) {
      g_watchdog = true;
      report();
    }
  }
  if (now - g_reported_at >= TETHER_STATE_MS) report();
}

}  // namespace stepper
