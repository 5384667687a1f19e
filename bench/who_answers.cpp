#include "bench/who_answers.hpp"

#include <fmt/format.h>

#include <map>
#include <vector>

#include "bench/data_files.hpp"
#include "bench/profiles.hpp"
#include "devices/instruments/register_reader.hpp"
#include "devices/modbus/client.hpp"

namespace calbench::bench {
using namespace devices::modbus;

namespace {
const char* article(const std::string& word) {
  return !word.empty() && std::string("aeiou").find(word[0]) != std::string::npos ? "an" : "a";
}

// Whether every register `profile` reads answers at `client`'s unit.
bool answers_as(ModbusClient& client, const Profile& profile) {
  std::vector<std::string> names;
  for (const auto& [name, reg] : profile.registers)
    if (reg.function == FunctionCode::read_holding_registers || reg.function == FunctionCode::read_input_registers)
      names.push_back(name);
  if (names.empty()) return false;
  return devices::read_registers(client, profile, names).has_value();
}
}  // namespace

std::string who_answers(const PortSpec& port, int unit, const std::string& asked, std::chrono::milliseconds timeout) {
  // Per instrument, the models that answer.
  std::map<std::string, std::vector<std::string>> found;
  auto client = ModbusClient::open(port, ClientOptions::within(timeout, 0, unit));
  if (!client) return "";  // the port itself is gone: nothing to say about the unit
  for (const auto& name : list_data(DataKind::profiles)) {
    auto profile = load_profile(name);
    if (!profile || profile->model == asked) continue;
    if (answers_as(**client, *profile)) found[to_string(profile->instrument)].push_back(profile->model);
  }
  std::string out;
  for (const auto& [instrument, models] : found) {
    std::string list;
    for (std::size_t k = 0; k < models.size(); ++k)
      list += (k == 0 ? "" : k + 1 == models.size() ? " or " : ", ") + models[k];
    out += fmt::format("{}{} {} {}", out.empty() ? "" : ", or ", article(models.front()), list, instrument);
  }
  return out;
}

Error not_this_model(const Error& e, const PortSpec& port, int unit, const std::string& model, const char* instrument,
                     std::chrono::milliseconds timeout) {
  if (e.kind != ErrorKind::device_exception && e.kind != ErrorKind::protocol) return e;
  const auto other = who_answers(port, unit, model, timeout);
  // The client's message starts with where it asked; this one says it once.
  std::string what = e.message;
  if (const auto prefix = fmt::format("{} unit {}: ", port.to_string(), unit); what.rfind(prefix, 0) == 0)
    what = what.substr(prefix.size());
  return Error(e.kind, fmt::format("{} unit {} answers, but not as {} {} {} ({}); {}: check --profile and --unit",
                                   port.to_string(), unit, article(model), model, instrument, what,
                                   other.empty() ? "no other built-in model's registers answer there either"
                                                 : other + " answers there"));
}

}  // namespace calbench::bench
