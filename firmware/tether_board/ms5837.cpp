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

#include "ms5837.h"

namespace ms5837 {

uint8_t crc4(const uint16_t prom[7]) {
  uint16_t words[8];
  for (int i = 0; i < 7; ++i) words[i] = prom[i];
  words[0] &= 0x0FFF;
  words[7] = 0;
  uint16_t remainder = 0;
  for (int i = 0; i < 16; ++i) {
    remainder ^= (i % 2) ? (words[i >> 1] & 0x00FF) : (words[i >> 1] >> 8);
    for (int bit = 0; bit < 8; ++bit) {
      remainder = (remainder & 0x8000) ? ((remainder << 1) ^ 0x3000) : (remainder << 1);
    }
  }
  return static_cast<uint8_t>((remainder >> 12) & 0x000F);
}

bool prom_valid(const uint16_t prom[7]) { return (prom[0] >> 12) == crc4(prom); }

void compensate(uint32_t d1, uint32_t d2, const uint16_t prom[7], bool second_order,
                int32_t *pressure_pa, int32_t *temperature_centi) {
  const int64_t c1 = prom[1], c2 = prom[2], c3 = prom[3], c4 = prom[4], c5 = prom[5],
                c6 = prom[6];
  const int64_t dt = static_cast<int64_t>(d2) - c5 * 256;
  int64_t temp = 2000 + ((dt * c6) >> 23);
  int64_t off = c2 * 65536 + ((c4 * dt) >> 7);
  int64_t sens = c1 * 32768 + ((c3 * dt) >> 8);
  if (second_order) {
    int64_t ti, offi, sensi;
    const int64_t low = temp - 2000;
    if (temp < 2000) {
      ti = (3 * dt * dt) >> 33;
      offi = (3 * low * low) >> 1;
      sensi = (5 * low * low) >> 3;
      if (temp < -1500) {
        const int64_t cold = temp + 1500;
        offi += 7 * cold * cold;
        sensi += 4 * cold * cold;
      }
    } else {
      ti = (2 * dt * dt) >> 37;
      offi = (low * low) >> 4;
      sensi = 0;
    }
    temp -= ti;
    off -= offi;
    sens -= sensi;
  }
  const int64_t pressure = (((static_cast<int64_t>(d1) * sens) >> 21) - off) >> 13;
  *pressure_pa = static_cast<int32_t>(pressure * 10);
  *temperature_centi = static_cast<int32_t>(temp);
}

}  // namespace ms5837
