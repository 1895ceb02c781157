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

// TM1, the line protocol of docs/serial_protocol.md, in plain C++ (no Arduino headers): the
// same checks and refusals as tether_mpc/core/protocol.py, tested on the host against the
// vectors both sides read (firmware/protocol_vectors.txt).

#ifndef TETHER_BOARD_TM1_H_
#define TETHER_BOARD_TM1_H_

#include <stddef.h>
#include <stdint.h>

namespace tm1 {

const size_t kMaxLine = 120;      // bytes, newline excluded
const uint32_t kMaxSeq = 65535;   // the sequence number wraps to 0 after this
const size_t kReasonSize = 96;    // an ERR reason, NUL included

// One decoded line: pointers into the caller's buffer (valid while it is).
struct Message {
  uint16_t seq;
  const char *verb;
  size_t verb_len;
  const char *fields;   // the text after the verb's comma (fields joined by ','), or ""
  size_t fields_len;
  size_t count;         // number of fields
};

// XOR of `len` bytes.
uint8_t checksum(const char *data, size_t len);

// Decode one line of `len` bytes (trailing '\r' and '\n' ignored). Returns true and fills
// `out`, or false with the reason in `reason` (kReasonSize bytes), as protocol.decode does.
bool decode(const char *line, size_t len, Message *out, char *reason);

// Field `index` of `message` (pointer and length); false when there is no such field.
bool field(const Message &message, size_t index, const char **text, size_t *len);

// Whether the verb is `verb` (NUL-terminated).
bool is_verb(const Message &message, const char *verb);

// The fields as numbers, as protocol.numbers does: exactly `count` fields, each a decimal
// number ([+-]digits[.digits][e[+-]digits], or inf/infinity/nan). False with the reason.
bool numbers(const Message &message, size_t count, double *values, char *reason);
// The same for integers ([+-]digits).
bool integers(const Message &message, size_t count, int32_t *values, char *reason);

// Whether `text` (`len` bytes) is a number (`integer` only: [+-]digits), with its value.
bool parse_number(const char *text, size_t len, bool integer, double *value);

// Encode `TM1,<seq>,<verb>[,<fields>]*XX\n` into `out` (`size` bytes); `fields` is the
// comma-joined field text or "" for none. Returns the length (newline included), or 0 when
// the line would be longer than kMaxLine (or does not fit `out`).
size_t encode(char *out, size_t size, uint16_t seq, const char *verb, const char *fields);

// An ERR reason made safe as a field: ',' becomes ';', '*' becomes '#', cut at 80 bytes.
void field_safe(char *reason);

// Cuts a byte stream into lines. An overlong line (more than kMaxLine bytes before its
// newline) is not kept: when its newline comes, `feed` reports it (`overlong` true, `length`
// its size) so the board can answer ERR for it as the Python side does.
class LineAssembler {
 public:
  LineAssembler() : len_(0), seen_(0) {}
  // Take one byte; true when a line is complete (`line()`/`length()`), or an overlong one
  // ended (`overlong()`). Blank lines are skipped.
  bool feed(char byte);
  const char *line() const { return buffer_; }
  size_t length() const { return len_; }
  bool overlong() const { return seen_ > kMaxLine + 1; }  // a '\r' may end it
  // Bytes the last line had (for an overlong one, counted up to 65535).
  uint16_t seen() const { return seen_; }

 private:
  char buffer_[kMaxLine + 2];
  size_t len_;
  uint16_t seen_;
  bool done_ = false;
};

// The sender's line counter.
class Sequence {
 public:
  Sequence() : value_(0) {}
  uint16_t advance() {
    value_ = static_cast<uint16_t>(value_ == kMaxSeq ? 0 : value_ + 1);
    return value_;
  }

 private:
  uint16_t value_;
};

}  // namespace tm1

#endif  // TETHER_BOARD_TM1_H_
