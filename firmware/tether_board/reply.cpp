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

#include "reply.h"

#include <stdio.h>
#include <string.h>

void send_line(Stream &port, tm1::Sequence &sequence, const char *verb, const char *fields) {
  char line[tm1::kMaxLine + 2];
  size_t len = tm1::encode(line, sizeof(line), sequence.advance(), verb, fields);
  if (len == 0) {
    len = tm1::encode(line, sizeof(line), sequence.advance(), "ERR", "reply too long");
  }
  port.write(reinterpret_cast<const uint8_t *>(line), len);
}

void send_error(Stream &port, tm1::Sequence &sequence, char *reason) {
  tm1::field_safe(reason);
  send_line(port, sequence, "ERR", reason);
}

void serve_port(Stream &port, tm1::Sequence &sequence, tm1::LineAssembler &assembler,
                bool (*handle)(const tm1::Message &, char *reason)) {
  // A bounded number of bytes per call: the other role's loop is not starved.
  for (int budget = 64; budget > 0 && port.available() > 0; --budget) {
    if (!assembler.feed(static_cast<char>(port.read()))) continue;
    char reason[tm1::kReasonSize];
    tm1::Message message;
    if (assembler.overlong()) {
      snprintf(reason, sizeof(reason), "line too long (%u bytes)", assembler.seen());
      send_error(port, sequence, reason);
    } else if (!tm1::decode(assembler.line(), assembler.length(), &message, reason) ||
               !handle(message, reason)) {
      send_error(port, sequence, reason);
    }
  }
}
