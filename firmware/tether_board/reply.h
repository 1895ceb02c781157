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

// Reply lines on a serial port, shared by the roles.

#ifndef TETHER_BOARD_REPLY_H_
#define TETHER_BOARD_REPLY_H_

#include <Arduino.h>

#include "tm1.h"

// Send `TM1,<seq>,<verb>[,<fields>]*XX` on `port` (a line that would be too long is cut to
// an ERR saying so).
void send_line(Stream &port, tm1::Sequence &sequence, const char *verb, const char *fields);
// Send ERR,<reason> (made safe as a field).
void send_error(Stream &port, tm1::Sequence &sequence, char *reason);
// Read what `port` has; for each complete line, call `handle` (a decoded message), or answer
// ERR for a refused one. Returns the lines taken.
void serve_port(Stream &port, tm1::Sequence &sequence, tm1::LineAssembler &assembler,
                bool (*handle)(const tm1::Message &, char *reason));

#endif  // TETHER_BOARD_REPLY_H_
