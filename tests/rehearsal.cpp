#include "tests/rehearsal.hpp"

#include <fmt/format.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "tests/support.hpp"

namespace calbench::test {

Child::Child(const std::vector<std::string>& args) {
  int in[2], out[2];
  if (pipe(in) != 0) return;
  if (pipe(out) != 0) {
    close(in[0]);
    close(in[1]);
    return;
  }
  pid_ = fork();
  if (pid_ == 0) {
    dup2(in[0], 0);
    dup2(out[1], 1);
    close(in[1]);
    close(out[0]);
    std::vector<char*> argv;
    const std::string bin = calbench_binary().string();
    argv.push_back(const_cast<char*>(bin.c_str()));
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    execv(bin.c_str(), argv.data());
    _exit(127);
  }
  close(in[0]);
  close(out[1]);
  to_ = in[1];
  from_ = fdopen(out[0], "r");
}

Child::~Child() {
  close_input();
  if (from_) fclose(from_);
  if (pid_ > 0 && !waited_) {
    kill(pid_, SIGTERM);
    waitpid(pid_, nullptr, 0);
  }
}

bool Child::line(std::string& text) {
  char buf[1 << 16];
  if (!from_ || !std::fgets(buf, sizeof buf, from_)) return false;
  text = buf;
  return true;
}

void Child::write_line(const std::string& text) {
  const std::string l = text + "\n";
  if (to_ < 0 || ::write(to_, l.data(), l.size()) != static_cast<ssize_t>(l.size()))
    throw std::runtime_error("the calbench child's stdin is closed: could not write '" + text + "'");
}

void Child::close_input() {
  if (to_ >= 0) close(to_);
  to_ = -1;
}

void Child::signal(int sig) {
  if (pid_ > 0) ::kill(pid_, sig);
}

int Child::wait(rusage* usage) {
  int status = 0;
  rusage ignored{};
  if (wait4(pid_, &status, 0, usage ? usage : &ignored) != pid_) return -1;
  waited_ = true;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

double cpu_seconds(pid_t pid) {
  std::ifstream f(fmt::format("/proc/{}/stat", pid));
  std::string stat((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  // The command name (field 2) is in parentheses and may hold spaces: count from after it.
  const auto close = stat.rfind(')');
  if (close == std::string::npos) return NAN;
  std::istringstream rest(stat.substr(close + 2));
  std::string field;
  unsigned long long utime = 0, stime = 0;
  for (int i = 3; i <= 15 && rest >> field; ++i) {
    if (i == 14) utime = std::stoull(field);
    if (i == 15) stime = std::stoull(field);
  }
  return static_cast<double>(utime + stime) / static_cast<double>(sysconf(_SC_CLK_TCK));
}

namespace {
std::vector<std::string> sim_args(const std::vector<std::string>& extra) {
  std::vector<std::string> a = {"sim", "--control", "--json"};
  a.insert(a.end(), extra.begin(), extra.end());
  return a;
}
}  // namespace

Simulator::Simulator(const std::vector<std::string>& extra) : process(sim_args(extra)) {
  std::string l;
  if (process.line(l)) endpoints = nlohmann::json::parse(l, nullptr, false);
  if (endpoints.is_discarded()) endpoints = nullptr;
}

std::string Simulator::bench_yaml(const std::string& nodes) const {
  return fmt::format(
      "bench: rehearsal\n"
      "inclinometer: {{profile: witmotion-wt901c-485, port: \"{0}\", unit: {1}}}\n"
      "turntable: {{profile: oriental-az, port: \"{0}\", unit: {2}}}\n{3}",
      endpoints["tcp"].get<std::string>(), endpoints["inclinometer"]["unit"].get<int>(),
      endpoints["turntable"]["unit"].get<int>(), nodes);
}

std::string Simulator::bench_with_chamber_yaml(const std::string& nodes) const {
  return bench_yaml(nodes) + fmt::format(
                                 "chamber: {{profile: watlow-ez-zone-pm, port: \"{}\", unit: {}, min_c: 0, max_c: 60, "
                                 "safe_c: 22}}\n",
                                 endpoints["tcp"].get<std::string>(), endpoints["chamber"]["unit"].get<int>());
}

double Simulator::chamber_set_point() const {
  auto r = run_calbench(fmt::format("read chamber --profile watlow-ez-zone-pm --port '{}' --unit {} --json",
                                    endpoints["tcp"].get<std::string>(), endpoints["chamber"]["unit"].get<int>()));
  if (r.exit_code != 0) return NAN;
  return nlohmann::json::parse(r.out)["set_point_c"].get<double>();
}

void Simulator::tilt(double x, double y) {
  process.write_line(fmt::format("tilt {:.9g} {:.9g}", x, y));
  std::string ack;
  if (!process.line(ack)) throw std::runtime_error("the simulator closed instead of answering a tilt");
  if (ack.rfind("tilt ", 0) != 0) throw std::runtime_error("the simulator answered a tilt with: " + ack);
}

}  // namespace calbench::test
