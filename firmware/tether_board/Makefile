# Copyright 2026 The tether_mpc authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

# The sketch for the Arduino Mega 2560 with Debian's arduino-mk (scripts/build_firmware.sh
# runs it): make ROLE=both|stepper|sensor; the ELF in build-mega-$(ROLE)/tether_board.elf.
ROLE ?= both
BOARD_TAG = mega
BOARD_SUB = atmega2560
ARDUINO_LIBS = Wire
TARGET = tether_board
OBJDIR = build-mega-$(ROLE)
MONITOR_PORT ?= /dev/ttyACM0
# Debian's avr-gcc 5.4: C++11, and no DECIMAL_DIG (the core's WString.cpp needs it).
CXXFLAGS_STD = -std=gnu++11
CPPFLAGS += -DDECIMAL_DIG=__DECIMAL_DIG__ -DTETHER_ROLE_$(shell echo $(ROLE) | tr a-z A-Z)=1
CXXFLAGS += -Wall

include /usr/share/arduino/Arduino.mk
