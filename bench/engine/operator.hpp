#pragma once
// Operators that answer a real bench's questions: a technician at a terminal
// (the instruction is shown; Enter means done, "a" aborts) and `--yes` for
// unattended motorised benches, which answers every question at once and
// leaves the check of the result to the instruments.
#include <iosfwd>
#include <nlohmann/json.hpp>
#include <string>

#include "bench/engine/bench.hpp"

namespace calbench::bench {

// With `json`, each question is one JSON line ({"event": "operator", ...,
// "placement": {...}}) and the answer one line: a program can be the operator.
class TerminalOperator : public Operator {
 public:
  TerminalOperator(std::istream& in, std::ostream& out, bool json = false) : in_(in), out_(out), json_(json) {}
  Expected<void> confirm(const std::string& step, const std::string& instruction, const Placement* where) override;
  std::string who() const override { return "operator"; }

 private:
  std::istream& in_;
  std::ostream& out_;
  bool json_;
};

class UnattendedOperator : public Operator {
 public:
  Expected<void> confirm(const std::string&, const std::string&, const Placement*) override { return {}; }
  std::string who() const override { return "--yes"; }
};

// The operator question as a JSON record ({"event": "operator", "step",
// "instruction", "placement"}): `run --json`'s and the station page's.
nlohmann::json operator_question(const std::string& step, const std::string& instruction, const Placement* where);

// "node +X up" for an axis, otherwise the direction and the inclinometer
// angles that a technician tilts the fixture to.
std::string describe_placement(const Placement& where, const Eigen::Matrix3d& node_to_fixture);

}  // namespace calbench::bench
