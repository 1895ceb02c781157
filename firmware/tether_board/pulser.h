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

  Pulser()
      : target_(0), rate_(0), steps_(0), frac_(0), last_(kIdleTicks), elapsed_(0),
        remaining_(0), waited_(0), planned_(0), forward_(true) {}

  // The rate to ramp to (the caller clamps it); call with interrupts off.
  void set_target(int32_t mhz) { target_ = mhz; }
  int32_t target() const { return target_; }
  // No more pulses, at once (STOP); call with interrupts off.
  void stop() {
    target_ = 0;
    rate_ = 0;
    frac_ = 0;
    remaining_ = 0;
  }
  int32_t rate() const { return rate_; }
  // Whether the call now due gives a pulse (so the interrupt can give it first).
  bool pulse_due() const { return rate_ != 0 && remaining_ <= waited_; }
  int32_t steps() const { return steps_; }

  // Called by the timer interrupt when the last wait has elapsed. While an interval runs it
  // is called every kPollTicks: a new target then re-plans the interval at once (a slow
  // rate does not hold off a faster command until its long interval ends).
  PulseEvent next() {
    PulseEvent event = {false, false, forward_, kIdleTicks};
    elapsed_ += waited_;
    remaining_ = remaining_ > waited_ ? remaining_ - waited_ : 0;
    if (rate_ == 0) {
      waited_ = kIdleTicks;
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
      elapsed_ = 0;
      remaining_ = DirSetupTicks;
      planned_ = target_;
      event.wait = waited_ = DirSetupTicks;
      return event;
    }
    if (remaining_ == 0) {
      event.pulse = true;
      steps_ += forward_ ? 1 : -1;
      last_ = elapsed_;
      elapsed_ = 0;
      planned_ = target_;
      if (!plan(last_, true)) {
        // Slow enough to stop: no more pulses this way. A reversal waits one interval at
        // the start rate before its DIR change and first pulse.
        rate_ = 0;
        event.wait = waited_ = TickHz / StartHz;
        remaining_ = 0;
        return event;
      }
    } else if (target_ != planned_) {
      planned_ = target_;
      if (!plan(elapsed_, true)) {
        // Slow, and told to stop or turn: at once, not after the interval under way (at a
        // crawl, seconds), no pulse lost (none was given), then the reversal's pause.
        rate_ = 0;
        event.wait = waited_ = TickHz / StartHz;
        remaining_ = 0;
        return event;
      }
    }
    // Polls cut off whole milliseconds, never a sliver too short for the timer to schedule.
    event.wait = waited_ = remaining_ < 2 * kPollTicks ? remaining_ : kPollTicks;
    return event;
  }

 private:
  static const uint32_t kPollTicks = TickHz / 1000;  // 1 ms

  // `current` moved toward `desired` by at most AccelHzPerS for `ticks`.
  static int32_t toward(int32_t current, int32_t desired, uint32_t ticks) {
    const int32_t ramp = static_cast<int32_t>((ticks > TickHz / 8 ? TickHz / 8 : ticks) *
                                              kRampPerTick);
    if (desired > current) return desired - current > ramp ? current + ramp : desired;
    if (desired < current) return current - desired > ramp ? current - ramp : desired;
    return current;
  }

  // The rate after `ramp_ticks` of ramping toward the target, and the interval to the next
  // pulse (from the last one). False when it is time to stop (only when `may_stop`).
  bool plan(uint32_t ramp_ticks, bool may_stop) {
    const int32_t current = forward_ ? rate_ : -rate_;
    const int32_t desired = forward_ ? target_ : -target_;  // negative: a reversal
    const uint32_t numerator = TickHz * 1000UL;
    // The ramp over the time between the middles of the last interval and the next: first
    // guessed from the last one alone, then with the next interval that guess gives (so that
    // speeding up and slowing down both keep to AccelHzPerS, and cancel out).
    int32_t magnitude = toward(current, desired, ramp_ticks);
    if (magnitude != desired && magnitude > 0) {
      uint32_t next = numerator / static_cast<uint32_t>(magnitude);
      magnitude = toward(current, desired, (ramp_ticks + next) / 2);
    }
    if (desired <= 0 && magnitude <= static_cast<int32_t>(StartHz * 1000UL)) {
      if (may_stop) return false;
      return true;
    }
    if (magnitude < 1) magnitude = 1;
    rate_ = forward_ ? magnitude : -magnitude;
    // Interval = TickHz / rate, its remainder carried so that the mean rate is exact.
    uint32_t interval = numerator / static_cast<uint32_t>(magnitude);
    frac_ += numerator % static_cast<uint32_t>(magnitude);
    if (frac_ >= static_cast<uint32_t>(magnitude)) {
      frac_ -= static_cast<uint32_t>(magnitude);
      ++interval;
    }
    remaining_ = interval > elapsed_ ? interval - elapsed_ : 1;
    return true;
  }

  volatile int32_t target_;
  volatile int32_t rate_;
  volatile int32_t steps_;
  uint32_t frac_;       // the interval's carried remainder (mHz * ticks)
  uint32_t last_;       // the last interval, ticks
  uint32_t elapsed_;    // since the last pulse (or the start), ticks
  uint32_t remaining_;  // until the next pulse, ticks
  uint32_t waited_;     // the wait the last call returned
  int32_t planned_;     // the target the interval was planned for
  bool forward_;
};

#endif  // TETHER_BOARD_PULSER_H_
