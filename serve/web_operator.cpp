#include "serve/web_operator.hpp"

#include <fmt/format.h>

#include <chrono>
#include <cmath>
#include <numbers>

#include "bench/engine/operator.hpp"
#include "core/units.hpp"

namespace calbench::serve {

namespace {
using core::kDeg;
}

Expected<void> WebOperator::confirm(const std::string& step, const std::string& instruction,
                                    const bench::Placement* where) {
  nlohmann::json q = bench::operator_question(step, instruction, where);
  const Eigen::Matrix3d node_to_fixture = [&] {
    std::lock_guard lock(m_);
    return node_to_fixture_;
  }();
  std::optional<Eigen::Vector3d> wanted;  // gravity in fixture axes, for the distance
  if (where) {
    if (where->spin_axis.squaredNorm() == 0 && !where->unknown) {
      wanted = (node_to_fixture * where->gravity).normalized();
      double x = 0, y = 0;
      bench::gravity_to_tilt(*wanted, x, y);
      q["placement"]["inclinometer_x_deg"] = x;
      q["placement"]["inclinometer_y_deg"] = y;
    }
  }
  {
    std::lock_guard lock(m_);
    asking_ = step;
    answer_.reset();
  }
  hub_.publish(q);
  std::unique_lock lock(m_);
  while (!answer_ && !cancelled_) {
    cv_.wait_for(lock, std::chrono::milliseconds(250));
    if (answer_ || cancelled_ || !wanted || !tilt_) continue;
    const auto tilt_now = tilt_;
    lock.unlock();
    if (const auto t = tilt_now()) {
      const Eigen::Vector3d g = bench::tilt_to_gravity((*t)[0], (*t)[1]);
      const double off = std::acos(std::clamp(g.dot(*wanted), -1.0, 1.0)) * kDeg;
      hub_.publish({{"event", "pose_distance"},
                    {"step", step},
                    {"inclinometer_x_deg", (*t)[0]},
                    {"inclinometer_y_deg", (*t)[1]},
                    {"off_deg", off}});
    }
    lock.lock();
  }
  const bool stopped = cancelled_ && !answer_;
  const bool abort = !stopped && *answer_ == Answer::abort;
  asking_.reset();
  lock.unlock();
  hub_.publish({{"event", "answered"}, {"step", step}, {"answer", stopped ? "stopped" : abort ? "abort" : "done"}});
  if (stopped)
    return fail(ErrorKind::interrupted,
                fmt::format("interrupted while the operator was asked at step '{}'; nothing finished is lost", step));
  if (abort) return fail(ErrorKind::bench, fmt::format("aborted by the operator at step '{}' (station page)", step));
  return {};
}

bool WebOperator::answer(const std::string& step, Answer a) {
  {
    std::lock_guard lock(m_);
    if (!asking_ || *asking_ != step || answer_) return false;
    answer_ = a;
  }
  cv_.notify_all();
  return true;
}

void WebOperator::cancel() {
  {
    std::lock_guard lock(m_);
    cancelled_ = true;
  }
  cv_.notify_all();
}

void WebOperator::set_bench(const Eigen::Matrix3d& node_to_fixture,
                            std::function<std::optional<Eigen::Vector2d>()> tilt) {
  std::lock_guard lock(m_);
  node_to_fixture_ = node_to_fixture;
  tilt_ = std::move(tilt);
}

std::optional<std::string> WebOperator::waiting_on() const {
  std::lock_guard lock(m_);
  return asking_;
}

}  // namespace calbench::serve
