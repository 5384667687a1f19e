#include "devices/sim/instruments.hpp"

#include <cmath>
#include <numbers>

namespace calbench::devices::sim {
using namespace modbus;

std::variant<std::vector<std::uint16_t>, ExceptionCode> SimDevice::read(FunctionCode fc, std::uint16_t address,
                                                                        std::uint16_t count) {
  std::lock_guard lock(mutex_);
  if (count == 0 || count > 125) return ExceptionCode::illegal_data_value;
  refresh(clock_->now_s());
  std::vector<std::uint16_t> out;
  for (std::uint32_t a = address; a < static_cast<std::uint32_t>(address) + count; ++a) {
    auto it = memory_.find(static_cast<std::uint16_t>(a));
    auto k = kind_.find(static_cast<std::uint16_t>(a));
    if (it == memory_.end()) return ExceptionCode::illegal_data_address;
    // An input register is not a holding register and vice versa.
    const bool ok = k->second == fc ||
                    (k->second == FunctionCode::write_multiple_registers && fc == FunctionCode::read_holding_registers);
    if (!ok) return ExceptionCode::illegal_data_address;
    out.push_back(it->second);
  }
  return out;
}

std::optional<ExceptionCode> SimDevice::write(std::uint16_t address, std::span<const std::uint16_t> values) {
  std::lock_guard lock(mutex_);
  for (std::size_t i = 0; i < values.size(); ++i) {
    auto k = kind_.find(static_cast<std::uint16_t>(address + i));
    if (k == kind_.end() || k->second == FunctionCode::read_input_registers) return ExceptionCode::illegal_data_address;
  }
  refresh(clock_->now_s());
  for (std::size_t i = 0; i < values.size(); ++i) memory_[static_cast<std::uint16_t>(address + i)] = values[i];
  on_write(address, values.size());
  return std::nullopt;
}

void SimDevice::store(const RegisterDef& reg, std::span<const double> physical) {
  const auto regs = reg.encode(physical);
  for (std::size_t i = 0; i < regs.size(); ++i) {
    memory_[static_cast<std::uint16_t>(reg.address + i)] = regs[i];
    kind_[static_cast<std::uint16_t>(reg.address + i)] = reg.function;
  }
}

void SimDevice::zero_registers(const Profile& profile) {
  for (const auto& [name, reg] : profile.registers) {
    std::vector<double> zero(static_cast<std::size_t>(reg.count), 0.0);
    store(reg, zero);
  }
}

std::optional<double> SimDevice::value(const std::string& name, int index) const {
  const auto* reg = profile().reg(name);
  if (!reg) return std::nullopt;
  std::vector<std::uint16_t> regs;
  for (int i = 0; i < reg->width(); ++i) regs.push_back(memory_.at(static_cast<std::uint16_t>(reg->address + i)));
  return reg->decode(regs, index);
}

// --- inclinometer -----------------------------------------------------------

SimInclinometer::SimInclinometer(Profile profile, InclinometerWorld world, std::uint64_t seed,
                                 std::shared_ptr<core::BenchClock> clock)
    : SimDevice(std::move(clock)), profile_(std::move(profile)), world_(world), rng_(seed) {
  std::uniform_real_distribution<double> u(-1, 1);
  bias_x_ = profile_.simulation.accuracy_deg * u(rng_);
  bias_y_ = profile_.simulation.accuracy_deg * u(rng_);
  set_unit(profile_.unit);
  zero_registers(profile_);
  refresh(clock_->now_s());
}

void SimInclinometer::reseed(std::uint64_t seed) {
  std::lock_guard lock(mutex_);
  rng_.seed(seed);
}

void SimInclinometer::set_tilt(double x_deg, double y_deg) {
  std::lock_guard lock(mutex_);
  world_.x_deg = x_deg;
  world_.y_deg = y_deg;
}

InclinometerWorld SimInclinometer::true_tilt() {
  std::lock_guard lock(mutex_);
  return world_;
}

void SimInclinometer::refresh(double) {
  std::normal_distribution<double> noise(0, profile_.simulation.noise_deg);
  // Resolution is the register's: encoding rounds to one count of the scale.
  auto put = [&](const char* name, double v) {
    if (const auto* r = profile_.reg(name)) {
      const double vv[1] = {v};
      store(*r, vv);
    }
  };
  put("x_deg", world_.x_deg + bias_x_ + noise(rng_));
  put("y_deg", world_.y_deg + bias_y_ + noise(rng_));
  put("temperature_c",
      profile_.simulation.temperature_c + 0.02 * noise(rng_) / std::max(1e-9, profile_.simulation.noise_deg));
}

// --- turntable ----------------------------------------------------------------

SimTurntable::SimTurntable(Profile profile, std::uint64_t seed, std::shared_ptr<core::BenchClock> clock)
    : SimDevice(std::move(clock)), profile_(std::move(profile)), rng_(seed) {
  last_ = start_ = clock_->now_s();
  set_unit(profile_.unit);
  zero_registers(profile_);
  refresh(clock_->now_s());
}

void SimTurntable::advance(double now) {
  const double dt = now - last_;
  last_ = now;
  if (dt <= 0) return;
  // Acceleration-limited approach to the target; the position integrates the rate.
  const double max_step = profile_.simulation.max_accel_dps2 * dt;
  const double before = rate_dps_;
  const double diff = target_dps_ - rate_dps_;
  // The target itself once within reach (rate + (target - rate) need not be target exactly).
  rate_dps_ = std::abs(diff) <= max_step ? target_dps_ : rate_dps_ + std::clamp(diff, -max_step, max_step);
  position_deg_ += 0.5 * (before + rate_dps_) * dt;
}

double SimTurntable::true_rate_dps() {
  std::lock_guard lock(mutex_);
  advance(clock_->now_s());
  return rate_dps_;
}

double SimTurntable::true_position_deg() {
  std::lock_guard lock(mutex_);
  advance(clock_->now_s());
  return position_deg_;
}

void SimTurntable::reach_target() {
  std::lock_guard lock(mutex_);
  advance(clock_->now_s());
  rate_dps_ = target_dps_;
  refresh(clock_->now_s());
}

void SimTurntable::raise_alarm(int code) {
  std::lock_guard lock(mutex_);
  advance(clock_->now_s());
  alarm_ = code;
  target_dps_ = 0;  // a drive in alarm stops (here: decelerates) on its own
}

void SimTurntable::refresh(double now) {
  advance(now);
  const auto& g = profile_.turntable;
  const double t = now - start_;
  const double ripple =
      std::abs(rate_dps_) > 1e-9
          ? profile_.simulation.ripple_dps * std::sin(2 * std::numbers::pi * profile_.simulation.ripple_hz * t)
          : 0.0;
  auto put = [&](const char* name, double v) {
    if (const auto* r = profile_.reg(name)) {
      const double vv[1] = {v};
      store(*r, vv);
    }
  };
  // Position in steps of the motor: table degrees through the gear.
  put("feedback_position", position_deg_ / 360.0 * g.steps_per_rev * g.gear);
  put("feedback_speed", g.to_device_speed(rate_dps_ + ripple));
  put("alarm_code", alarm_);
  if (const auto* st = profile_.reg("status")) {
    double flags = 0;
    auto bit = [&](const char* name, bool on) {
      auto it = st->bits.find(name);
      if (it != st->bits.end() && on) flags += std::ldexp(1.0, it->second);
    };
    bit("ready", alarm_ == 0);
    bit("alarm", alarm_ != 0);
    bit("moving", std::abs(rate_dps_) > 1e-6);
    const double vv[1] = {flags};
    store(*st, vv);
  }
}

bool SimTurntable::matches(const Command& cmd, std::optional<double>* speed) const {
  const auto& step = cmd.steps[static_cast<std::size_t>(cmd.trigger)];
  const auto* reg = profile_.reg(step.reg);
  for (std::size_t i = 0; i < step.values.size(); ++i) {
    const auto v = value(step.reg, static_cast<int>(i));
    if (!v) return false;
    if (step.values[i]) {
      if (std::abs(*v - *step.values[i]) > 1e-9 * std::max(1.0, std::abs(*step.values[i]))) return false;
    }
  }
  (void)reg;
  // The `speed` value may sit in this step or in an earlier one.
  for (const auto& s : cmd.steps)
    for (std::size_t i = 0; i < s.values.size(); ++i)
      if (!s.values[i]) *speed = value(s.reg, static_cast<int>(i));
  return true;
}

void SimTurntable::on_write(std::uint16_t address, std::size_t count) {
  auto touches = [&](const Command& cmd) {
    const auto* reg = profile_.reg(cmd.steps[static_cast<std::size_t>(cmd.trigger)].reg);
    return reg && address < reg->address + reg->width() && reg->address < address + count;
  };
  std::optional<double> speed;
  if (const auto* stop = profile_.command("stop"); stop && touches(*stop) && matches(*stop, &speed)) {
    target_dps_ = 0;
    return;
  }
  if (const auto* run = profile_.command("run"); run && touches(*run) && matches(*run, &speed) && speed) {
    if (alarm_ == 0) target_dps_ = profile_.turntable.from_device_speed(*speed);
  }
}

// --- chamber -------------------------------------------------------------------

SimChamber::SimChamber(Profile profile, std::shared_ptr<core::BenchClock> clock)
    : SimDevice(std::move(clock)), profile_(std::move(profile)) {
  last_ = clock_->now_s();
  set_c_ = air_c_ = node_c_ = profile_.simulation.ambient_c;
  set_unit(profile_.unit);
  zero_registers(profile_);
  const double sp[1] = {set_c_};
  store(*profile_.reg("set_point"), sp);
  // The loop's mode register, if the profile switches it: the value of the run and stop writes to it.
  const auto written_to_mode = [&](const char* name) -> std::optional<double> {
    if (const auto* cmd = profile_.command(name))
      for (const auto& step : cmd->steps)
        if (step.reg == "control_mode" && !step.values.empty()) return step.values[0];
    return std::nullopt;
  };
  run_value_ = written_to_mode("run");
  stop_value_ = written_to_mode("stop");
  if (const auto* mode = profile_.reg("control_mode"); mode && run_value_) {
    const double v[1] = {*run_value_};
    store(*mode, v);
  }
  refresh(last_);
}

void SimChamber::advance(double now) {
  const double dt = now - last_;
  last_ = now;
  if (dt <= 0) return;
  const double ta = profile_.simulation.air_tau_s, tn = profile_.simulation.node_tau_s;
  // Exact for a constant set point: the air's step response, and the node's
  // response to it (the sum of two exponentials; equal constants are the limit).
  // The air goes to the set point while the loop runs, to ambient while it is off.
  const double target = running_ ? set_c_ : profile_.simulation.ambient_c;
  const double ea = std::exp(-dt / ta), en = std::exp(-dt / tn);
  const double a0 = air_c_ - target, n0 = node_c_ - target;
  const double coupling = std::abs(ta - tn) < 1e-9 ? a0 * dt / tn * en : a0 * ta / (ta - tn) * (ea - en);
  air_c_ = target + a0 * ea;
  node_c_ = target + n0 * en + coupling;
}

bool SimChamber::running() {
  std::lock_guard lock(mutex_);
  return running_;
}

double SimChamber::air_c() {
  std::lock_guard lock(mutex_);
  advance(clock_->now_s());
  return air_c_;
}

double SimChamber::node_c() {
  std::lock_guard lock(mutex_);
  advance(clock_->now_s());
  return node_c_;
}

double SimChamber::set_point_c() {
  std::lock_guard lock(mutex_);
  return set_c_;
}

void SimChamber::refresh(double now) {
  advance(now);
  const double pv[1] = {air_c_};
  store(*profile_.reg("process_value"), pv);
  if (const auto* w = profile_.reg("working_set_point")) {
    const double sp[1] = {set_c_};
    store(*w, sp);
  }
}

void SimChamber::on_write(std::uint16_t address, std::size_t count) {
  const auto written = [&](const modbus::RegisterDef& reg) {
    return address < reg.address + reg.width() && reg.address < address + count;
  };
  if (written(*profile_.reg("set_point")))
    if (const auto v = value("set_point")) {
      advance(clock_->now_s());  // the air so far followed the old set point
      set_c_ = *v;
    }
  if (const auto* mode = profile_.reg("control_mode"); mode && written(*mode))
    if (const auto v = value("control_mode")) {
      advance(clock_->now_s());
      if (run_value_ && *v == *run_value_) running_ = true;
      if (stop_value_ && *v == *stop_value_) running_ = false;
    }
}

}  // namespace calbench::devices::sim
