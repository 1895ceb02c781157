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

// The step pulse generator: the rate ramp and the interval to the next pulse, in plain C++
// (no Arduino headers), run from the board's pulse timer interrupt. Rates are in mHz, signed
// (positive pays cable out); time in the board's timer ticks.

#ifndef TETHER_BOARD_PULSER_H_
#define TETHER_BOARD_PULSER_H_

#include <stdint.h>

// What the timer interrupt does now, and when it is called next.
struct PulseEvent {
  bool pulse;        // give one step pulse now (in the direction last set)
  bool set_dir;      // set the DIR output to `forward` first
  bool forward;
  uint32_t wait;     // ticks until the next call
};

// `TickHz` timer ticks per second, `AccelHzPerS` the ramp, `StartHz` the rate a move starts
// from rest at (and stops from), `DirSetupTicks` between a DIR change and the next pulse.
template <uint32_t TickHz, uint32_t AccelHzPerS, uint32_t StartHz, uint32_t DirSetupTicks>
class Pulser {
 public:
  // mHz of rate change per tick of interval (exact: checked at compile time).
  static const uint32_t kRampPerTick = AccelHzPerS * 1000UL / TickHz;
  static_assert(AccelHzPerS * 1000ULL % TickHz == 0, "ramp per tick must be whole mHz");
  static_assert(TickHz * 1000ULL <= 0xFFFFFFFFULL, "TickHz * 1000 must fit 32 bits");
  static const uint32_t kIdleTicks = TickHz / 2000;  // 0.5 ms between looks when stopped

  Pulser() : target_(0), rate_(0), steps_(0), frac_(0), last_(kIdleTicks), forward_(true) {}

  // The rate to ramp to (the caller clamps it); call with interrupts off.
  void set_target(int32_t mhz) { target_ = mhz; }
  int32_t target() const { return target_; }
  // No more pulses, at once (STOP); call with interrupts off.
  void stop() {
    target_ = 0;
    rate_ = 0;
    frac_ = 0;
  }
  int32_t rate() const { return rate_; }
  int32_t steps() const { return steps_; }

  // Called by the timer interrupt when the last wait has elapsed.
  PulseEvent next() {
    PulseEvent event = {false, false, forward_, kIdleTicks};
    if (rate_ == 0) {
      if (target_ == 0) return event;
      // Start from rest: DIR first, the first pulse after its setup time.
      forward_ = target_ > 0;
      event.set_dir = true;
      event.forward = forward_;
      uint32_t magnitude = forward_ ? target_ : -target_;
      if (magnitude > StartHz * 1000UL) magnitude = StartHz * 1000UL;
      rate_ = forward_ ? static_cast<int32_t>(magnitude) : -static_cast<int32_t>(magnitude);
      frac_ = 0;
      last_ = DirSetupTicks;
      event.wait = DirSetupTicks;
      return event;
    }
    event.pulse = true;
    steps_ += forward_ ? 1 : -1;
    // The ramp: at most AccelHzPerS times the interval just finished.
    int32_t magnitude = forward_ ? rate_ : -rate_;
    int32_t desired = forward_ ? target_ : -target_;  // negative: a reversal
    uint32_t ramp = (last_ > TickHz / 8 ? TickHz / 8 : last_) * kRampPerTick;
    if (desired > magnitude) {
      magnitude = (desired - magnitude > static_cast<int32_t>(ramp))
          ? magnitude + static_cast<int32_t>(ramp) : desired;
    } else if (desired < magnitude) {
      magnitude = (magnitude - desired > static_cast<int32_t>(ramp))
          ? magnitude - static_cast<int32_t>(ramp) : desired;
    }
    if (desired <= 0 && magnitude <= static_cast<int32_t>(StartHz * 1000UL)) {
      // Slow enough to stop: no more pulses this way. A reversal waits one interval at the
      // start rate before its DIR change and first pulse.
      rate_ = 0;
      last_ = kIdleTicks;
      event.wait = TickHz / StartHz;
      return event;
    }
    if (magnitude < 1) magnitude = 1;
    rate_ = forward_ ? magnitude : -magnitude;
    // Interval = TickHz / rate, its remainder carried so that the mean rate is exact.
    const uint32_t numerator = TickHz * 1000UL;
    uint32_t wait = numerator / static_cast<uint32_t>(magnitude);
    frac_ += numerator % static_cast<uint32_t>(magnitude);
    if (frac_ >= static_cast<uint32_t>(magnitude)) {
      frac_ -= static_cast<uint32_t>(magnitude);
      ++wait;
    }
    last_ = wait;
    event.wait = wait;
    return event;
  }

 private:
  volatile int32_t target_;
  volatile int32_t rate_;
  volatile int32_t steps_;
  uint32_t frac_;
  uint32_t last_;
  bool forward_;
};

#endif  // TETHER_BOARD_PULSER_H_
