#pragma once
// The operator behind the station page: a question is an `operator` event
// (the step, the instruction, the wanted placement) and the run waits, as it
// waits for a technician at a terminal, until the page answers Done or Abort.
// While it waits it reads the inclinometer about four times a second and
// sends how far the bracket is from the wanted pose (`pose_distance`).
#include <condition_variable>
#include <functional>
#include <mutex>
#include <optional>
#include <string>

#include "bench/engine/bench.hpp"
#include "serve/event_hub.hpp"

namespace calbench::serve {

enum class Answer { done, abort };

class WebOperator : public bench::Operator {
 public:
  explicit WebOperator(EventHub& hub) : hub_(hub) {}
  Expected<void> confirm(const std::string& step, const std::string& instruction,
                         const bench::Placement* where) override;
  std::string who() const override { return "station page"; }

  // The page's answer to the question of `step`; false when nothing asks it.
  bool answer(const std::string& step, Answer a);
  // Ends any wait as an interruption (the run is being stopped; it resumes).
  void cancel();
  // Once the bench is open: its bracket (a placement's inclinometer angles)
  // and the inclinometer's reading now (x, y degrees), read while a pose is asked.
  void set_bench(const Eigen::Matrix3d& node_to_fixture, std::function<std::optional<Eigen::Vector2d>()> tilt);
  std::optional<std::string> waiting_on() const;

 private:
  EventHub& hub_;
  Eigen::Matrix3d node_to_fixture_ = Eigen::Matrix3d::Identity();
  std::function<std::optional<Eigen::Vector2d>()> tilt_;
  mutable std::mutex m_;
  std::condition_variable cv_;
  std::optional<std::string> asking_;  // the step asked about
  std::optional<Answer> answer_;
  bool cancelled_ = false;
};

}  // namespace calbench::serve
