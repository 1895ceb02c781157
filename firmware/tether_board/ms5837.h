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

// MS5837-30BA: PROM CRC-4 and the datasheet's first- and second-order compensation, in plain
// C++ (no Arduino headers), the same integer arithmetic as tether_mpc/core/ms5837.py (its
// floor divisions are arithmetic shifts of signed 64-bit values here).

#ifndef TETHER_BOARD_MS5837_H_
#define TETHER_BOARD_MS5837_H_

#include <stdint.h>

namespace ms5837 {

const uint8_t kAddress = 0x76;      // 7-bit I2C address
const uint8_t kReset = 0x1E;
const uint8_t kPromRead = 0xA0;     // + 2 * word
const uint8_t kConvertD1 = 0x4A;    // pressure, OSR 8192
const uint8_t kConvertD2 = 0x5A;    // temperature, OSR 8192
const uint8_t kAdcRead = 0x00;
const uint16_t kConversionUs = 18100;  // datasheet maximum at OSR 8192 is 18.08 ms

// CRC-4 of PROM words 0..6 (the CRC nibble of word 0 ignored).
uint8_t crc4(const uint16_t prom[7]);

// Whether the CRC nibble of word 0 matches.
bool prom_valid(const uint16_t prom[7]);

// Pressure (Pa, a multiple of 10) and temperature (0.01 degC) from raw D1/D2.
void compensate(uint32_t d1, uint32_t d2, const uint16_t prom[7], bool second_order,
                int32_t *pressure_pa, int32_t *temperature_centi);

}  // namespace ms5837

#endif  // TETHER_BOARD_MS5837_H_
