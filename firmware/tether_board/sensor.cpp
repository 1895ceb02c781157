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

#include "sensor.h"

#include <stdio.h>
#include <string.h>
#include <Wire.h>

#include "config.h"
#include "ms5837.h"
#include "reply.h"
#include "tm1.h"

namespace sensor {

namespace {

enum State { kStart, kResetWait, kIdle, kConvertD1, kWaitD1, kConvertD2, kWaitD2, kFailed };

Stream *g_port = 0;
tm1::Sequence g_sequence;
tm1::LineAssembler g_assembler;
State g_state = kStart;
bool g_raw = false;          // MODE,RAW (else PT)
bool g_have_prom = false;
uint16_t g_prom[7];
uint32_t g_since = 0;        // us: when the current wait began
uint32_t g_retry_at = 0;     // ms
uint32_t g_d1 = 0;
uint32_t g_d2 = 0;            // the last temperature conversion
uint8_t g_d1_since_d2 = 0;    // pressure conversions since it
uint32_t g_next_at = 0;       // us: when the next reading's D1 starts

bool command(uint8_t code) {
  Wire.beginTransmission(ms5837::kAddress);
  Wire.write(code);
  return Wire.endTransmission() == 0;
}

bool read(uint8_t code, uint8_t count, uint32_t *value) {
  if (!command(code)) return false;
  if (Wire.requestFrom(ms5837::kAddress, count) != count) return false;
  *value = 0;
  for (uint8_t i = 0; i < count; ++i) *value = (*value << 8) | static_cast<uint8_t>(Wire.read());
  return true;
}

void fail(const char *what) {
  g_d2 = 0;  // a new temperature first, after the retry
  char reason[tm1::kReasonSize];
  snprintf(reason, sizeof(reason), "%s", what);
  send_error(*g_port, g_sequence, reason);
  g_state = kFailed;
  g_retry_at = millis() + TETHER_SENSOR_RETRY_MS;
}

void not_answering() {
  g_have_prom = false;  // read again when it answers (it may be another sensor)
  char reason[tm1::kReasonSize];
  snprintf(reason, sizeof(reason), "sensor not answering on I2C (address 0x%02X); retrying",
           ms5837::kAddress);
  fail(reason);
}

bool read_prom() {
  for (uint8_t i = 0; i < 7; ++i) {
    uint32_t word;
    if (!read(ms5837::kPromRead + 2 * i, 2, &word)) {
      not_answering();
      return false;
    }
    g_prom[i] = static_cast<uint16_t>(word);
  }
  if (!ms5837::prom_valid(g_prom)) {
    char reason[tm1::kReasonSize];
    snprintf(reason, sizeof(reason), "PROM CRC mismatch: stored 0x%x, computed 0x%x (bad read "
             "or wrong sensor)", g_prom[0] >> 12, ms5837::crc4(g_prom));
    g_have_prom = false;
    fail(reason);
    return false;
  }
  g_have_prom = true;
  return true;
}

void emit(uint32_t d1, uint32_t d2) {
  char fields[40];
  if (g_raw) {
    snprintf(fields, sizeof(fields), "%lu,%lu", static_cast<unsigned long>(d1),
             static_cast<unsigned long>(d2));
    send_line(*g_port, g_sequence, "RAW", fields);
    return;
  }
  int32_t pressure, centi;
  ms5837::compensate(d1, d2, g_prom, true, &pressure, &centi);
  int32_t magnitude = centi < 0 ? -centi : centi;
  snprintf(fields, sizeof(fields), "%ld,%s%ld.%02ld", static_cast<long>(pressure),
           centi < 0 ? "-" : "", static_cast<long>(magnitude / 100),
           static_cast<long>(magnitude % 100));
  send_line(*g_port, g_sequence, "PT", fields);
}

bool handle(const tm1::Message &message, char *reason) {
  if (tm1::is_verb(message, "MODE")) {
    const char *text;
    size_t len;
    bool one = message.count == 1 && tm1::field(message, 0, &text, &len);
    if (one && len == 2 && memcmp(text, "PT", 2) == 0) {
      g_raw = false;
    } else if (one && len == 3 && memcmp(text, "RAW", 3) == 0) {
      g_raw = true;
    } else {
      strcpy(reason, "MODE must be PT or RAW");
      return false;
    }
  } else if (tm1::is_verb(message, "PROM?")) {
    if (!g_have_prom) {
      strcpy(reason, "no PROM: the sensor has not answered yet");
      return false;
    }
    char fields[48];
    snprintf(fields, sizeof(fields), "%u,%u,%u,%u,%u,%u,%u", g_prom[0], g_prom[1], g_prom[2],
             g_prom[3], g_prom[4], g_prom[5], g_prom[6]);
    send_line(*g_port, g_sequence, "PROM", fields);
  } else {
    char verb[24];
    size_t n = message.verb_len < sizeof(verb) - 1 ? message.verb_len : sizeof(verb) - 1;
    memcpy(verb, message.verb, n);
    verb[n] = 0;
    snprintf(reason, tm1::kReasonSize, "unknown command %s", verb);
    return false;
  }
  return true;
}

}  // namespace

void begin(Stream &port) {
  g_port = &port;
  Wire.begin();
  Wire.setClock(400000);
#if defined(WIRE_HAS_TIMEOUT)
  Wire.setWireTimeout(25000, true);  // a stuck bus is reported, never a hang
#endif
  g_state = kStart;
}

void poll() {
  serve_port(*g_port, g_sequence, g_assembler, handle);
  uint32_t now = micros();
  switch (g_state) {
    case kFailed:
      if (static_cast<int32_t>(millis() - g_retry_at) >= 0) g_state = kStart;
      break;
    case kStart:
      if (!command(ms5837::kReset)) {
        not_answering();
        break;
      }
      g_since = now;
      g_state = kResetWait;
      break;
    case kResetWait:  // the reset reloads the PROM: 2.8 ms
      if (now - g_since >= 5000 && read_prom()) {
        g_state = kConvertD2;
      }
      break;
    case kIdle:  // one reading each TETHER_SENSOR_PERIOD_US, its D1 just before it is sent
      if (static_cast<int32_t>(now - g_next_at) < 0) break;
      g_next_at += TETHER_SENSOR_PERIOD_US;
      if (static_cast<int32_t>(now - g_next_at) > 0) g_next_at = now + TETHER_SENSOR_PERIOD_US;
      g_state = kConvertD1;
      break;
    case kConvertD1:
      if (!command(ms5837::kConvertD1)) {
        not_answering();
        break;
      }
      g_since = now;
      g_state = kWaitD1;
      break;
    case kWaitD1:
      if (now - g_since < ms5837::kConversionUs) break;
      if (!read(ms5837::kAdcRead, 3, &g_d1)) {
        not_answering();
        break;
      }
      if (g_d1 == 0) {
        fail("sensor conversion read as 0 (read before it ended)");
        break;
      }
      emit(g_d1, g_d2);
      // The temperature changes slowly: a D2 after every TETHER_D1_PER_D2-th reading, in the
      // time until the next one (so the pressure is never older than one conversion).
      g_state = ++g_d1_since_d2 >= TETHER_D1_PER_D2 ? kConvertD2 : kIdle;
      break;
    case kConvertD2:
      if (!command(ms5837::kConvertD2)) {
        not_answering();
        break;
      }
      g_since = now;
      g_state = kWaitD2;
      break;
    case kWaitD2:
      if (now - g_since < ms5837::kConversionUs) break;
      if (!read(ms5837::kAdcRead, 3, &g_d2)) {
        not_answering();
        break;
      }
      if (g_d2 == 0) {
        fail("sensor conversion read as 0 (read before it ended)");
        break;
      }
      g_d1_since_d2 = 0;
      g_state = kIdle;
      break;
  }
}

}  // namespace sensor
