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

#include "tm1.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

namespace tm1 {

namespace {

const char kVersion[] = "TM1";

bool is_upper_hex(char c) { return (c >= '0' && c <= '9') || (c >= 'A' && c <= 'F'); }
bool is_digit(char c) { return c >= '0' && c <= '9'; }

int hex_value(char c) { return c <= '9' ? c - '0' : c - 'A' + 10; }

// Append `text` (`len` bytes) to `out` as Python's repr() of a str would show it (ASCII).
void append_repr(char *out, size_t size, const char *text, size_t len) {
  bool has_single = memchr(text, '\'', len) != NULL;
  bool has_double = memchr(text, '"', len) != NULL;
  char quote = (has_single && !has_double) ? '"' : '\'';
  size_t at = strlen(out);
  char piece[5];
  for (size_t i = 0; i <= len + 1 && at + 1 < size; ++i) {
    if (i == 0 || i == len + 1) {
      piece[0] = quote;
      piece[1] = 0;
    } else {
      unsigned char c = static_cast<unsigned char>(text[i - 1]);
      if (c == '\\' || c == static_cast<unsigned char>(quote)) {
        piece[0] = '\\'; piece[1] = static_cast<char>(c); piece[2] = 0;
      } else if (c == '\n') {
        strcpy(piece, "\\n");
      } else if (c == '\r') {
        strcpy(piece, "\\r");
      } else if (c == '\t') {
        strcpy(piece, "\\t");
      } else if (c < 0x20 || c >= 0x7f) {
        snprintf(piece, sizeof(piece), "\\x%02x", c);
      } else {
        piece[0] = static_cast<char>(c); piece[1] = 0;
      }
    }
    size_t n = strlen(piece);
    if (at + n >= size) break;
    memcpy(out + at, piece, n + 1);
    at += n;
  }
}

}  // namespace

uint8_t checksum(const char *data, size_t len) {
  uint8_t value = 0;
  for (size_t i = 0; i < len; ++i) value ^= static_cast<uint8_t>(data[i]);
  return value;
}

bool decode(const char *line, size_t len, Message *out, char *reason) {
  while (len > 0 && (line[len - 1] == '\n' || line[len - 1] == '\r')) --len;
  reason[0] = 0;
  if (len > kMaxLine) {
    snprintf(reason, kReasonSize, "line too long (%u bytes)", static_cast<unsigned>(len));
    return false;
  }
  for (size_t i = 0; i < len; ++i) {
    if (static_cast<unsigned char>(line[i]) >= 0x80) {
      strcpy(reason, "garbled line (not ASCII)");
      return false;
    }
  }
  const char *star = NULL;
  for (size_t i = len; i > 0; --i) {
    if (line[i - 1] == '*') {
      star = line + i - 1;
      break;
    }
  }
  size_t body_len = star ? static_cast<size_t>(star - line) : 0;
  if (!star || len - body_len - 1 != 2) {
    strcpy(reason, "truncated or garbled line (no checksum): ");
    append_repr(reason, kReasonSize, line, len < 40 ? len : 40);
    return false;
  }
  if (!is_upper_hex(star[1]) || !is_upper_hex(star[2])) {
    strcpy(reason, "garbled checksum ");
    append_repr(reason, kReasonSize, star + 1, 2);
    strcat(reason, " (two upper-case hex digits)");
    return false;
  }
  uint8_t given = static_cast<uint8_t>(hex_value(star[1]) * 16 + hex_value(star[2]));
  uint8_t computed = checksum(line, body_len);
  if (given != computed) {
    snprintf(reason, kReasonSize, "bad checksum %c%c (computed %02X)", star[1], star[2],
             computed);
    return false;
  }
  // parts[0]: the version.
  const char *comma = static_cast<const char *>(memchr(line, ',', body_len));
  size_t first_len = comma ? static_cast<size_t>(comma - line) : body_len;
  if (first_len != 3 || memcmp(line, kVersion, 3) != 0) {
    strcpy(reason, "protocol version ");
    append_repr(reason, kReasonSize, line, first_len);
    strcat(reason, ", this side speaks TM1");
    return false;
  }
  // parts[1]: the sequence number; parts[2]: the verb.
  const char *seq = comma ? comma + 1 : NULL;
  const char *end = line + body_len;
  const char *seq_end = seq ? static_cast<const char *>(memchr(seq, ',', end - seq)) : NULL;
  bool digits = seq && seq_end && seq_end > seq;
  for (const char *p = seq; digits && p < seq_end; ++p) digits = is_digit(*p);
  const char *verb = seq_end ? seq_end + 1 : NULL;
  const char *verb_end = verb ? static_cast<const char *>(memchr(verb, ',', end - verb)) : NULL;
  if (!verb_end) verb_end = end;
  if (!digits || !verb || verb_end == verb) {
    strcpy(reason, "malformed line ");
    append_repr(reason, kReasonSize, line, body_len < 40 ? body_len : 40);
    strcat(reason, ": expected TM1,<seq>,<VERB>,...");
    return false;
  }
  size_t seq_len = static_cast<size_t>(seq_end - seq);
  uint32_t value = 0;
  for (size_t i = 0; i < seq_len && i < 6; ++i) value = value * 10 + (seq[i] - '0');
  if (seq_len > 5 || value > kMaxSeq) {
    char shown[13];
    size_t n = seq_len < 12 ? seq_len : 12;
    memcpy(shown, seq, n);
    shown[n] = 0;
    snprintf(reason, kReasonSize, "sequence number %s out of range 0..%lu", shown,
             static_cast<unsigned long>(kMaxSeq));
    return false;
  }
  out->seq = static_cast<uint16_t>(value);
  out->verb = verb;
  out->verb_len = static_cast<size_t>(verb_end - verb);
  if (verb_end < end) {
    out->fields = verb_end + 1;
    out->fields_len = static_cast<size_t>(end - verb_end - 1);
    out->count = 1;
    for (size_t i = 0; i < out->fields_len; ++i) out->count += out->fields[i] == ',';
  } else {
    out->fields = verb_end;
    out->fields_len = 0;
    out->count = 0;
  }
  return true;
}

bool field(const Message &message, size_t index, const char **text, size_t *len) {
  if (index >= message.count) return false;
  const char *p = message.fields;
  const char *end = message.fields + message.fields_len;
  for (size_t i = 0; i < index; ++i) p = static_cast<const char *>(memchr(p, ',', end - p)) + 1;
  const char *stop = static_cast<const char *>(memchr(p, ',', end - p));
  *text = p;
  *len = static_cast<size_t>((stop ? stop : end) - p);
  return true;
}

bool is_verb(const Message &message, const char *verb) {
  size_t n = strlen(verb);
  return message.verb_len == n && memcmp(message.verb, verb, n) == 0;
}

bool parse_number(const char *text, size_t len, bool integer, double *value) {
  size_t i = 0;
  if (i < len && (text[i] == '+' || text[i] == '-')) ++i;
  if (!integer) {
    static const char *const kWords[] = {"infinity", "inf", "nan"};
    for (const char *word : kWords) {
      size_t n = strlen(word);
      if (len - i == n) {
        bool same = true;
        for (size_t k = 0; k < n && same; ++k) same = (text[i + k] | 0x20) == word[k];
        if (same) {
          *value = word[0] == 'n' ? NAN : (text[0] == '-' ? -INFINITY : INFINITY);
          return true;
        }
      }
    }
  }
  size_t whole = 0, fraction = 0;
  while (i < len && is_digit(text[i])) { ++i; ++whole; }
  if (!integer && i < len && text[i] == '.') {
    ++i;
    while (i < len && is_digit(text[i])) { ++i; ++fraction; }
  }
  if (whole + fraction == 0) return false;
  if (!integer && i < len && (text[i] == 'e' || text[i] == 'E')) {
    ++i;
    if (i < len && (text[i] == '+' || text[i] == '-')) ++i;
    size_t exponent = 0;
    while (i < len && is_digit(text[i])) { ++i; ++exponent; }
    if (exponent == 0) return false;
  }
  if (i != len) return false;
  char copy[kMaxLine + 1];
  memcpy(copy, text, len);
  copy[len] = 0;
  *value = strtod(copy, NULL);
  return true;
}

namespace {

bool convert(const Message &message, size_t count, bool integer, double *values,
             int32_t *ints, char *reason) {
  char verb[kMaxLine + 1];
  memcpy(verb, message.verb, message.verb_len);
  verb[message.verb_len] = 0;
  if (message.count != count) {
    snprintf(reason, kReasonSize, "%.24s needs %u field(s), got %u", verb,
             static_cast<unsigned>(count), static_cast<unsigned>(message.count));
    return false;
  }
  for (size_t i = 0; i < count; ++i) {
    const char *text;
    size_t len;
    double value = 0;
    field(message, i, &text, &len);
    if (!parse_number(text, len, integer, &value) ||
        (integer && (value > 2147483647.0 || value < -2147483648.0))) {
      char shown[kMaxLine + 1];
      size_t n = message.fields_len < 40 ? message.fields_len : 40;
      memcpy(shown, message.fields, n);
      shown[n] = 0;
      snprintf(reason, kReasonSize, "%.24s: field(s) %.40s do not parse", verb, shown);
      return false;
    }
    if (integer) {
      ints[i] = static_cast<int32_t>(strtol(text, NULL, 10));
    } else {
      values[i] = value;
    }
  }
  return true;
}

}  // namespace

bool numbers(const Message &message, size_t count, double *values, char *reason) {
  return convert(message, count, false, values, NULL, reason);
}

bool integers(const Message &message, size_t count, int32_t *values, char *reason) {
  return convert(message, count, true, NULL, values, reason);
}

size_t encode(char *out, size_t size, uint16_t seq, const char *verb, const char *fields) {
  if (size < kMaxLine + 2) return 0;
  int n = snprintf(out, size, "%s,%u,%s%s%s", kVersion, static_cast<unsigned>(seq), verb,
                   fields[0] ? "," : "", fields);
  if (n < 0 || static_cast<size_t>(n) + 3 > kMaxLine) return 0;
  uint8_t sum = checksum(out, static_cast<size_t>(n));
  snprintf(out + n, size - n, "*%02X\n", sum);
  return static_cast<size_t>(n) + 4;
}

void field_safe(char *reason) {
  for (char *p = reason; *p; ++p) {
    if (*p == ',') *p = ';';
    if (*p == '*') *p = '#';
  }
  if (strlen(reason) > 80) reason[80] = 0;
}

bool LineAssembler::feed(char byte) {
  if (done_) {
    len_ = 0;
    seen_ = 0;
    done_ = false;
  }
  if (byte == '\n') {
    // Blank (whitespace-only) lines are skipped, as the Python splitter skips them.
    bool blank = seen_ <= kMaxLine + 1;
    for (size_t i = 0; blank && i < len_; ++i) {
      blank = strchr(" \t\r\v\f", buffer_[i]) != NULL;
    }
    if (blank) {
      len_ = 0;
      seen_ = 0;
      return false;
    }
    buffer_[len_] = 0;
    done_ = true;
    return true;
  }
  if (seen_ < 65535) ++seen_;
  if (len_ < kMaxLine + 1) buffer_[len_++] = byte;
  return false;
}

}  // namespace tm1
