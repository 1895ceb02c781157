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

// Host test (g++) of the firmware's plain C++ modules: the TM1 parser and encoder and the
// MS5837 arithmetic against firmware/protocol_vectors.txt (the vectors the Python side's
// test/test_protocol.py reads too), and the pulse generator's ramp and mean rate.
// Usage: test_host VECTORS_FILE; prints each failure and a summary, exits 1 on a failure.

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "ms5837.h"
#include "pulser.h"
#include "tm1.h"

namespace {

int g_failures = 0;
int g_checks = 0;

void check(bool ok, int line, const std::string &what) {
  ++g_checks;
  if (!ok) {
    ++g_failures;
    printf("FAIL line %d: %s\n", line, what.c_str());
  }
}

std::vector<std::string> split(const std::string &text, char by) {
  std::vector<std::string> parts;
  std::string part;
  std::istringstream stream(text);
  while (std::getline(stream, part, by)) parts.push_back(part);
  if (!text.empty() && text[text.size() - 1] == by) parts.push_back("");
  return parts;
}

std::string unescape(const std::string &text) {
  std::string out;
  for (size_t i = 0; i < text.size(); ++i) {
    if (text[i] == '\\' && i + 3 < text.size() + 0 && text[i + 1] == 'x') {
      out += static_cast<char>(strtol(text.substr(i + 2, 2).c_str(), NULL, 16));
      i += 3;
    } else {
      out += text[i];
    }
  }
  return out;
}

void decode_vector(int line, const std::string &input, const std::string &result,
                   const std::string &detail) {
  std::string bytes = unescape(input);
  tm1::Message message;
  char reason[tm1::kReasonSize];
  bool ok = tm1::decode(bytes.data(), bytes.size(), &message, reason);
  if (result == "ok") {
    std::string got;
    if (ok) {
      got = std::to_string(message.seq) + "," + std::string(message.verb, message.verb_len);
      for (size_t i = 0; i < message.count; ++i) {
        const char *text;
        size_t len;
        tm1::field(message, i, &text, &len);
        got += "," + std::string(text, len);
      }
    }
    check(ok && got == detail, line, "decode " + input + ": got " + (ok ? got : reason));
  } else {
    check(!ok && strstr(reason, detail.c_str()) != NULL, line,
          "decode " + input + ": expected a refusal with '" + detail + "', got " +
          (ok ? "ok" : reason));
  }
}

void number_vector(int line, bool integer, const std::string &input, const std::string &result,
                   const std::string &detail) {
  // One field, even an empty one (encode() would write none): the line built by hand.
  std::string body = "TM1,1,X," + input;
  char sum[4];
  snprintf(sum, sizeof(sum), "%02X", tm1::checksum(body.data(), body.size()));
  std::string encoded = body + "*" + sum;
  tm1::Message message;
  char reason[tm1::kReasonSize];
  bool decoded = tm1::decode(encoded.data(), encoded.size(), &message, reason);
  double value = 0;
  int32_t whole = 0;
  bool ok = decoded && (integer ? tm1::integers(message, 1, &whole, reason)
                                : tm1::numbers(message, 1, &value, reason));
  if (integer) value = whole;
  if (result == "ok") {
    double want = strtod(detail.c_str(), NULL);
    bool same = (isnan(want) && isnan(value)) || want == value;
    check(ok && same, line, "number '" + input + "': got " + (ok ? std::to_string(value) : reason));
  } else {
    check(!ok && strstr(reason, "do not parse"), line, "number '" + input + "' taken");
  }
}

void encode_vector(int line, const std::string &input, const std::string &result) {
  std::vector<std::string> parts = split(input, ',');
  std::string fields;
  for (size_t i = 2; i < parts.size(); ++i) fields += (i > 2 ? "," : "") + parts[i];
  char out[tm1::kMaxLine + 2];
  size_t len = tm1::encode(out, sizeof(out), static_cast<uint16_t>(atoi(parts[0].c_str())),
                           parts[1].c_str(), fields.c_str());
  if (result == "too long") {
    check(len == 0, line, "encode " + input + " not refused");
  } else {
    check(len > 0 && std::string(out, len) == result + "\n", line,
          "encode " + input + ": got " + std::string(out, len));
  }
}

std::vector<long> longs(const std::string &text) {
  std::vector<long> values;
  for (const std::string &part : split(text, ',')) values.push_back(atol(part.c_str()));
  return values;
}

void crc_vector(int line, const std::string &input, const std::string &result) {
  std::vector<long> words = longs(input);
  uint16_t prom[7];
  for (int i = 0; i < 7; ++i) prom[i] = static_cast<uint16_t>(words[i]);
  check(ms5837::crc4(prom) == atoi(result.c_str()), line, "crc4 " + input);
}

void compensate_vector(int line, const std::string &input, const std::string &result) {
  std::vector<long> given = longs(input);
  std::vector<long> want = longs(result);
  uint16_t prom[7];
  for (int i = 0; i < 7; ++i) prom[i] = static_cast<uint16_t>(given[2 + i]);
  for (int order = 0; order < 2; ++order) {
    int32_t pa, centi;
    ms5837::compensate(static_cast<uint32_t>(given[0]), static_cast<uint32_t>(given[1]), prom,
                       order == 0, &pa, &centi);
    check(pa == want[2 * order] && centi == want[2 * order + 1], line,
          "compensate " + input + " order " + std::to_string(2 - order) + ": got " +
          std::to_string(pa) + "," + std::to_string(centi));
  }
}

// The pulse generator at 2 MHz: never above the target, the ramp per interval, the mean rate.
void pulser_checks() {
  typedef Pulser<2000000UL, 6000, 100, 40> TestPulser;
  TestPulser pulser;
  double t = 0, last_pulse = -1, last_interval = 0, integral = 0, max_jump = 0;
  long pulses = 0;
  int32_t target = 1500000;
  pulser.set_target(target);
  bool reversed = false;
  while (t < 4.0) {
    if (!reversed && t > 2.0) {
      pulser.set_target(-700000);  // a reversal: ramp down, stop, DIR, ramp up
      reversed = true;
    }
    bool due = pulser.pulse_due();
    PulseEvent event = pulser.next();
    check(due == event.pulse, __LINE__, "pulse_due() disagrees with next()");
    if (event.pulse) {
      ++pulses;
      if (last_pulse >= 0) {
        double interval = t - last_pulse;
        if (last_interval > 0 && interval < 0.05 && last_interval < 0.05) {
          // |rate change| <= 6000 Hz/s times the time between the intervals' middles
          // (2 % for the discrete steps), one tick either side
          double jump = fabs(1.0 / interval - 1.0 / last_interval) -
                        6000.0 * 1.02 * (interval + last_interval) / 2 -
                        (1.0 / interval) * (1.0 / interval) * 1e-6;
          if (jump > max_jump) max_jump = jump;
        }
        check(1.0 / interval <= 1500.0 * 1.0005, __LINE__, "a pulse above 1500 Hz");
        last_interval = interval;
      }
      last_pulse = t;
    }
    t += event.wait / 2e6;
    integral += fabs(static_cast<double>(pulser.rate())) / 1000.0 * (event.wait / 2e6);
  }
  check(max_jump <= 0, __LINE__, "ramp faster than 6000 Hz/s by " + std::to_string(max_jump));
  check(fabs(pulses - integral) <= 2, __LINE__, "pulses " + std::to_string(pulses) +
        " vs integral of the rate " + std::to_string(integral));
  check(pulser.rate() == -700000, __LINE__, "reversal not completed");
  pulser.stop();
  check(pulser.rate() == 0 && !pulser.next().pulse, __LINE__, "stop");
  // A crawl (0.6 Hz: 1.7 s between pulses) does not hold off a faster command.
  TestPulser slow;
  slow.set_target(600);
  double u = 0;
  while (u < 0.05) u += slow.next().wait / 2e6;
  slow.set_target(1200000);
  while (u < 0.4) u += slow.next().wait / 2e6;
  check(slow.rate() == 1200000, __LINE__, "still at " + std::to_string(slow.rate()) +
        " mHz 0.35 s after a 1200 Hz command");
  // Nor a reversal: at 0.245 Hz (4 s between pulses), told -30 Hz, it turns within 30 ms.
  TestPulser turn;
  turn.set_target(245);
  double v = 0;
  while (v < 0.05) v += turn.next().wait / 2e6;
  turn.set_target(-30000);
  double turned = -1;
  while (v < 1.0 && turned < 0) {
    PulseEvent event = turn.next();
    if (event.pulse && turn.steps() < 1) turned = v;
    v += event.wait / 2e6;
  }
  check(turned > 0 && turned < 0.05 + 0.03, __LINE__, "the reversal from a crawl took " +
        std::to_string(turned - 0.05) + " s");
}

}  // namespace

int main(int argc, char **argv) {
  if (argc != 2) {
    fprintf(stderr, "usage: %s VECTORS_FILE\n", argv[0]);
    return 2;
  }
  std::ifstream file(argv[1]);
  if (!file) {
    fprintf(stderr, "cannot read %s\n", argv[1]);
    return 2;
  }
  std::string text;
  int line = 0, vectors = 0;
  while (std::getline(file, text)) {
    ++line;
    if (text.empty() || text[0] == '#') continue;
    std::vector<std::string> parts = split(text, '\t');
    parts.resize(4);
    ++vectors;
    if (parts[0] == "decode") {
      decode_vector(line, parts[1], parts[2], parts[3]);
    } else if (parts[0] == "number" || parts[0] == "integer") {
      number_vector(line, parts[0] == "integer", parts[1], parts[2], parts[3]);
    } else if (parts[0] == "encode") {
      encode_vector(line, parts[1], parts[2]);
    } else if (parts[0] == "crc4") {
      crc_vector(line, parts[1], parts[2]);
    } else if (parts[0] == "compensate") {
      compensate_vector(line, parts[1], parts[2]);
    } else {
      check(false, line, "unknown vector kind " + parts[0]);
    }
  }
  pulser_checks();
  printf("%d vectors, %d checks, %d failed\n", vectors, g_checks, g_failures);
  return g_failures ? 1 : 0;
}
