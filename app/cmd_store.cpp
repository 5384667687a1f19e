// calbench store info|import|sync, history, calibration (and calibration
// withdraw): the calibration store from the command line (store/store.hpp).
#include <fmt/format.h>
#include <fmt/ranges.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <iostream>
#include <nlohmann/json.hpp>

#include "app/commands.hpp"
#include "app/options.hpp"
#include "app/output.hpp"
#include "bench/node_history.hpp"
#include "bench/store_use.hpp"
#include "calib/calibration_export.hpp"
#include "calib/calibration_file.hpp"
#include "calib/methods.hpp"
#include "core/who.hpp"
#include "reports/svg_plot.hpp"

namespace calbench::cli {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// Opens the store or says why not; a store that is off is an error for these commands.
std::optional<OpenedStore> open_or_say(const StoreOptions& o) {
  auto s = open_store_required(o);
  if (!s) {
    spdlog::error("{}", s.error().message);
    return std::nullopt;
  }
  return std::move(*s);
}

std::string vec(const json& v, const char* fmt_one) {
  std::vector<std::string> parts;
  if (v.is_array())
    for (const auto& x : v) parts.push_back(fmt::format(fmt::runtime(fmt_one), x.get<double>()));
  return "[" + fmt::format("{}", fmt::join(parts, " ")) + "]";
}

std::string history_text(const json& h) {
  std::string out = fmt::format("{}: {} calibration{}, oldest first\n", h["serial"].get<std::string>(),
                                h["calibrations"].size(), h["calibrations"].size() == 1 ? "" : "s");
  for (const auto& e : h["calibrations"]) {
    std::string held;
    if (e["held_out"].contains("tilt_rmse_deg"))
      held += fmt::format(", held out tilt {:.4f}°", e["held_out"]["tilt_rmse_deg"].get<double>());
    if (e["held_out"].contains("worst_rate_pct"))
      held += fmt::format(", rate {:.3f} % at worst", e["held_out"]["worst_rate_pct"].get<double>());
    out += fmt::format("  {}  {}  station {}, operator {}, procedure {}: accel {}, gyro {}{}{}\n",
                       e["finished"].get<std::string>(), e["outcome"].get<std::string>(),
                       e["station"].get<std::string>(), e["operator"].get<std::string>(),
                       e["procedure"].get<std::string>(), e["accel"].get<std::string>(), e["gyro"].get<std::string>(),
                       held, e["withdrawn"].is_null() ? "" : " — WITHDRAWN: " + e["withdrawn"].get<std::string>());
    for (const char* sensor : {"accel", "gyro"}) {
      if (!e["linear"].contains(sensor)) continue;
      const auto& l = e["linear"][sensor];
      out += fmt::format("      {} S {} O {}", sensor, vec(l["sensitivity"], "{:.4f}"), vec(l["offset"], "{:.2f}"));
      if (e["change"].is_object() && e["change"].contains(sensor))
        out += fmt::format("  (change S {} O {})", vec(e["change"][sensor]["sensitivity"], "{:+.4f}"),
                           vec(e["change"][sensor]["offset"], "{:+.2f}"));
      out += "\n";
    }
    out += fmt::format("      session {}\n", e["session"].get<std::string>());
  }
  return out;
}

// Days between two store times.
double days_between(const std::string& older, const std::string& newer) {
  auto secs = [](const std::string& t) {
    std::tm tm{};
    std::sscanf(t.c_str(), "%d-%d-%dT%d:%d:%d", &tm.tm_year, &tm.tm_mon, &tm.tm_mday, &tm.tm_hour, &tm.tm_min,
                &tm.tm_sec);
    tm.tm_year -= 1900;
    tm.tm_mon -= 1;
    return static_cast<double>(timegm(&tm));
  };
  return (secs(newer) - secs(older)) / 86400.0;
}

}  // namespace

Runner add_store_command(CLI::App& app) {
  struct Args {
    StoreOptions store;
    std::vector<std::string> folders;
    bool json = false;
  };
  auto a = std::make_shared<Args>();
  auto* cmd =
      app.add_subcommand("store", "the calibration store: info, import folders made before it, sync the outbox");
  cmd->require_subcommand(1);
  cmd->add_flag("--json", a->json, "print JSON: one object (info, sync) or one per folder (import)");
  auto* info = cmd->add_subcommand("info", "where the store is, its schema version and what it holds");
  add_store_options(info, a->store, false);
  auto* import = cmd->add_subcommand("import", "record finished sessions and `calbench fit` folders into the store");
  import->add_option("folders", a->folders, "session or fit folders")->required();
  add_store_options(import, a->store, true);
  auto* sync =
      cmd->add_subcommand("sync", "send what waits in the outbox (records made while the store was unreachable)");
  add_store_options(sync, a->store, false);
  for (auto* sub : {info, import, sync}) sub->fallthrough();  // `store info --json`
  cmd->footer(
      "A finished `calbench run` or `resume` and `calbench fit` record into the store themselves; a record that "
      "cannot be sent waits in $XDG_DATA_HOME/calbench/outbox/ and goes with the next command that opens the "
      "store, or `store sync`. Recording a folder twice records it once. docs/store.md.");
  return [a, info, import, sync] {
    auto s = open_or_say(a->store);
    if (!s) return 1;
    if (info->parsed()) {
      auto i = s->store->info();
      if (!i) {
        spdlog::error("{}", i.error().message);
        return 1;
      }
      if (a->json)
        std::cout << json{{"store", i->where},
                          {"schema", i->schema},
                          {"records", i->records},
                          {"nodes", i->nodes},
                          {"sessions", i->sessions},
                          {"files", i->files},
                          {"withdrawals", i->withdrawals}}
                         .dump()
                  << "\n";
      else
        std::cout << fmt::format(
            "store {}: schema version {}; {} records of {} nodes from {} sessions, {} calibration files, {} "
            "withdrawn\n",
            i->where, i->schema, i->records, i->nodes, i->sessions, i->files, i->withdrawals);
      return 0;
    }
    if (import->parsed()) {
      const RecordContext ctx{core::host_name(),
                              a->store.operator_name.empty() ? core::login_name() : a->store.operator_name};
      int bad = 0;
      for (const auto& f : a->folders) {
        auto rs = records_from_folder(f, ctx);
        if (!rs) {
          spdlog::error("{}", rs.error().message);
          ++bad;
          continue;
        }
        auto n = s->store->record(*rs);
        if (!n) {
          spdlog::error("{}", n.error().message);
          ++bad;
          continue;
        }
        if (a->json)
          std::cout << json{{"folder", f}, {"nodes", rs->size()}, {"new", *n}}.dump() << "\n";
        else
          std::cout << fmt::format("{}: {} node{}, {} new\n", f, rs->size(), rs->size() == 1 ? "" : "s", *n);
      }
      return bad ? 1 : 0;
    }
    (void)sync;
    // What stays: records kept for another store are named, with how they are sent.
    const auto others = outbox_for_other_stores(s->uri);
    if (a->json) {
      std::cout << json{{"store", s->store->database().describe()},
                        {"sent", s->sent_from_outbox},
                        {"waiting_for_other_stores", others}}
                       .dump()
                << "\n";
      return 0;
    }
    std::cout << fmt::format("store {}: {} record{} sent from the outbox\n", s->store->database().describe(),
                             s->sent_from_outbox, s->sent_from_outbox == 1 ? "" : "s");
    if (!others.empty())
      std::cout << fmt::format(
          "{} folder{} in the outbox wait{} for another store (the one {} recorded for; `calbench store sync "
          "--store URI` with it sends them): {}\n",
          others.size(), others.size() == 1 ? "" : "s", others.size() == 1 ? "s" : "",
          others.size() == 1 ? "it was" : "they were", fmt::join(others, ", "));
    return 0;
  };
}

Runner add_history_command(CLI::App& app) {
  struct Args {
    StoreOptions store;
    std::string serial;
    bool json = false;
  };
  auto a = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("history", "every calibration of a node in the store, oldest first");
  cmd->add_option("serial", a->serial, "node serial")->required();
  add_store_options(cmd, a->store, false);
  cmd->add_flag("--json", a->json, "print one JSON object");
  cmd->footer(
      "Per calibration: when it finished, station, operator, procedure, outcome, the recommended methods and "
      "their held-out scores, S and O of eq. 6 (the linear method's) and their change since the calibration "
      "before.");
  return [a] {
    auto s = open_or_say(a->store);
    if (!s) return 1;
    auto h = s->store->history(a->serial);
    if (!h) {
      spdlog::error("{}", h.error().message);
      return 1;
    }
    if (h->empty()) {
      spdlog::error("the store {} has no calibration of {}", s->store->database().describe(), a->serial);
      return 1;
    }
    const json j = history_json(a->serial, *h);
    std::cout << (a->json ? j.dump() + "\n" : history_text(j));
    return 0;
  };
}

Runner add_calibration_command(CLI::App& app) {
  struct Args {
    StoreOptions store;
    std::string serial, at, method = "recommended", format = "json", out, session, reason;
    double max_age_days = 365;
    bool strict = false, json = false;
  };
  auto a = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("calibration", "a node's calibration valid at a date, from the store");
  cmd->add_option("serial", a->serial, "node serial");
  cmd->add_option("--at", a->at,
                  "ISO 8601 date or time (2026-12-15 is the end of that day; 2026-12-15T22:45:00Z; no zone: UTC); "
                  "default now");
  cmd->add_option("--method", a->method,
                  "a method's file (full, linear, newton, piecewise:N, datasheet, thermal-linear, thermal-full, "
                  "thermal-bias) instead of the node's recommended calibration");
  cmd->add_option("--format", a->format,
                  "json (the file as the session wrote it, same checksum) | yaml | csv | c-header");
  cmd->add_option("-o,--output", a->out, "output file, written atomically (default, or -: standard output)");
  cmd->add_option("--max-age", a->max_age_days, "days: warn when the calibration is older than this at --at")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_flag("--strict", a->strict,
                "an error, not a warning, when it is older than --max-age or a newer one was withdrawn");
  cmd->add_flag("--json", a->json, "with -o FILE: print one JSON object saying what was written, from which session");
  add_store_options(cmd, a->store, false);
  auto* withdraw =
      cmd->add_subcommand("withdraw", "take a node's calibration of one session out of use (never deleted)");
  withdraw->add_option("serial", a->serial, "node serial")->required();
  withdraw->add_option("--session", a->session, "the session id (`calbench history SERIAL`)")->required();
  withdraw->add_option("--reason", a->reason, "why")->required();
  add_store_options(withdraw, a->store, true);
  cmd->footer("The calibration valid at a date is the latest one finished at or before it that is not withdrawn.");
  return [a, withdraw] {
    if (a->serial.empty()) {
      spdlog::error("give the node's serial: calbench calibration SERIAL");
      return 2;
    }
    if (withdraw->parsed()) {
      auto s = open_or_say(a->store);
      if (!s) return 1;
      const std::string who = a->store.operator_name.empty() ? core::login_name() : a->store.operator_name;
      if (auto w = s->store->withdraw(a->serial, a->session, a->reason, who); !w) {
        spdlog::error("{}", w.error().message);
        return 1;
      }
      std::cerr << fmt::format("withdrew the calibration of {} from session {}\n", a->serial, a->session);
      return 0;
    }
    // What was asked is checked before the store is opened.
    auto format = calib::parse_export_format(a->format);
    if (!format) {  // a command line refused, as export's
      spdlog::error("{}", format.error().message);
      return 2;
    }
    if (a->json && (a->out.empty() || is_stdout(a->out))) {
      spdlog::error("--json says what was written: give -o FILE (the calibration itself goes to standard output)");
      return 1;
    }
    auto at = a->at.empty() ? Expected<std::string>(store::utc_now()) : store::parse_utc(a->at);
    if (!at) {
      spdlog::error("--at: {}", at.error().message);
      return 1;
    }
    std::string method = "recommended";
    if (a->method != method) {
      auto m = calib::parse_method(a->method);
      if (!m) {
        spdlog::error("--method: {}", m.error().message);
        return 1;
      }
      method = m->name();  // as the file names it: piecewise:3
    }
    auto s = open_or_say(a->store);
    if (!s) return 1;
    auto found = s->store->calibration_at(a->serial, *at, method);
    if (!found) {
      spdlog::error("{}", found.error().message);
      return 1;
    }
    if (!*found) {
      spdlog::error("the store {} has no {} calibration of {} finished at or before {} (withdrawn ones are not used)",
                    s->store->database().describe(), method, a->serial, *at);
      return 1;
    }
    const auto& r = **found;
    // Handed out because a newer one was withdrawn: said, and refused with --strict.
    if (auto history = s->store->history(a->serial))
      if (const auto msg = bench::withdrawn_newer_note(a->serial, *history, r, *at)) {
        if (a->strict) {
          spdlog::error("{}", *msg);
          return 1;
        }
        spdlog::warn("{}", *msg);
      }
    const double age = days_between(r.finished_utc, *at);
    if (age > a->max_age_days) {
      const std::string msg = fmt::format(
          "the calibration of {} valid at {} is {:.0f} days old (finished {}; "
          "--max-age {:.0f})",
          a->serial, *at, age, r.finished_utc, a->max_age_days);
      if (a->strict) {
        spdlog::error("{}", msg);
        return 1;
      }
      spdlog::warn("{}", msg);
    }
    std::string content = r.files[0].content;
    if (*format != calib::ExportFormat::json) {
      auto cal = calib::read_calibration(content, r.files[0].name);
      if (!cal) {
        spdlog::error("{}", cal.error().message);
        return 1;
      }
      content = calib::export_calibration(*cal, *format);
    }
    const std::string target = a->out.empty() ? "-" : a->out;
    if (auto w = write_output(target, content); !w) {
      spdlog::error("{}", w.error().message);
      return 1;
    }
    if (a->json)
      std::cout << json{{"wrote", a->out},         {"serial", a->serial},
                        {"session", r.session_id}, {"finished", r.finished_utc},
                        {"file", r.files[0].name}, {"sha256", r.files[0].sha256},
                        {"format", a->format}}
                       .dump()
                << "\n";
    else if (!is_stdout(target))
      std::cerr << fmt::format("wrote {} ({} of session {}, finished {})\n", a->out, r.files[0].name, r.session_id,
                               r.finished_utc);
    return 0;
  };
}

}  // namespace calbench::cli

namespace calbench::cli {
namespace {

struct FleetOptions {
  double due_days = 365, max_change_pct = 1.0, max_change_counts = 10;
};

struct FleetNode {
  std::string serial, latest, outcome;
  double age_days = 0;
  bool due = false, withdrawn = false;
  std::vector<std::string> moved;  // "accel S y +2.70 %"
  // Why it is due: withdrawn, not PASS, or too old.
  std::string why() const { return withdrawn ? "withdrawn" : outcome != "PASS" ? "not PASS" : due ? "due" : ""; }
};

const char* kAxes = "xyz";

std::vector<FleetNode> fleet_nodes(const std::vector<store::NodeRecord>& all, const FleetOptions& o,
                                   const std::string& now) {
  std::vector<FleetNode> out;
  for (std::size_t i = 0; i < all.size(); ++i) {
    const bool last = i + 1 == all.size() || all[i + 1].serial != all[i].serial;
    if (!last) continue;
    const auto& r = all[i];
    FleetNode n{r.serial, r.finished_utc,          r.outcome, days_between(r.finished_utc, now),
                false,    r.withdrawn.has_value(), {}};
    n.due = n.age_days > o.due_days || r.outcome != "PASS" || n.withdrawn;
    if (i > 0 && all[i - 1].serial == r.serial) {
      const json now_l = linear_of(r), before = linear_of(all[i - 1]);
      for (const char* sensor : {"accel", "gyro"}) {
        if (!now_l.contains(sensor) || !before.contains(sensor)) continue;
        for (int k = 0; k < 3; ++k) {
          const auto& sa = now_l[sensor]["sensitivity"];
          const auto& sb = before[sensor]["sensitivity"];
          const auto& oa = now_l[sensor]["offset"];
          const auto& ob = before[sensor]["offset"];
          if (sa.size() == 3 && sb.size() == 3) {
            const double pct = 100 * (sa[k].get<double>() - sb[k].get<double>()) / sb[k].get<double>();
            if (std::abs(pct) > o.max_change_pct)
              n.moved.push_back(fmt::format("{} S {} {:+.2f} %", sensor, kAxes[k], pct));
          }
          if (oa.size() == 3 && ob.size() == 3) {
            const double d = oa[k].get<double>() - ob[k].get<double>();
            if (std::abs(d) > o.max_change_counts)
              n.moved.push_back(fmt::format("{} O {} {:+.1f} counts", sensor, kAxes[k], d));
          }
        }
      }
    }
    out.push_back(std::move(n));
  }
  return out;
}

// Each node's temperature coefficients, from its valid calibration (`latest`: a record a node, with
// its files): per sensor with a thermal section, the linear terms of bias (counts/°C) and scale
// (ppm/°C) per axis, and the range.
std::string thermal_table(const std::vector<store::NodeRecord>& latest) {
  using reports::escape_html;
  std::string rows;
  for (const auto& record : latest) {
    for (const auto& f : record.files) {
      if (f.method != calib::kRecommendedMethod) continue;
      auto cal = calib::parse_calibration(f.content, f.name);
      if (!cal) continue;
      for (const auto* s : {&cal->accel, &cal->gyro}) {
        if (!*s || !(*s)->thermal) continue;
        const auto& t = *(*s)->thermal;
        std::string cells;
        for (const bool scale : {false, true})
          for (const auto& ax : t.axes) {
            const auto& p = scale ? ax.scale : ax.bias;
            cells += fmt::format("<td>{}</td>", p.order() == 0
                                                    ? std::string("0")
                                                    : fmt::format("{:.4g}", p.coefficients[0] * (scale ? 1e6 : 1)));
          }
        rows += fmt::format("<tr><td>{}</td><td>{}</td><td>{}</td><td>{:.1f}..{:.1f} (ref {:.1f})</td>{}</tr>",
                            escape_html(record.serial), s == &cal->accel ? "accel" : "gyro",
                            reports::method_swatch_svg((*s)->method) + escape_html((*s)->method), t.min_c, t.max_c,
                            t.reference_c, cells);
      }
    }
  }
  if (rows.empty()) return "";
  return "<h2>Temperature coefficients</h2><p>Of each node's latest calibration with a thermal model: the linear "
         "term of each axis's bias (counts/°C) and scale (ppm/°C) about the reference temperature (0: that "
         "axis does not change with temperature; the calibration file has the higher orders and their "
         "uncertainty).</p><table><tr><th>node</th><th>sensor</th><th>method</th><th>fitted °C</th><th>bias "
         "x</th><th>bias y</th><th>bias z</th><th>scale x</th><th>scale y</th><th>scale z</th></tr>" +
         rows + "</table>";
}

std::string fleet_html(const std::string& where, const std::vector<store::NodeRecord>& all,
                       const std::vector<FleetNode>& nodes, const FleetOptions& o,
                       const std::vector<store::NodeRecord>& valid) {
  using reports::escape_html;
  std::string h = fmt::format(
      "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><meta http-equiv=\"Content-Security-Policy\" "
      "content=\"default-src 'none'; style-src 'unsafe-inline'\"><title>calbench fleet</title><style>{} "
      "tr.due td {{ background: #fde2dd; }} td {{ text-align: left; }}</style></head><body>",
      reports::report_stylesheet());
  h += fmt::format(
      "<h1>Fleet</h1><p>{} nodes in {}; due: older than {:.0f} days, not PASS, or withdrawn; moved: S by more "
      "than {:.2g} % or O by more than {:.3g} counts since the calibration before.</p>",
      nodes.size(), escape_html(where), o.due_days, o.max_change_pct, o.max_change_counts);
  h += "<table><tr><th>node</th><th>latest calibration</th><th>age (days)</th><th>outcome</th><th>due</th><th>moved "
       "since "
       "the one before</th></tr>";
  for (const auto& n : nodes) {
    std::vector<std::string> moved;
    for (const auto& m : n.moved) moved.push_back(escape_html(m));
    h += fmt::format("<tr{}><td>{}</td><td>{}</td><td>{:.0f}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                     n.due ? " class=\"due\"" : "", escape_html(n.serial), escape_html(n.latest), n.age_days,
                     escape_html(n.outcome), n.why(), fmt::join(moved, ", "));
  }
  h += "</table>";
  h += thermal_table(valid);
  h += "<h2>Parameters against calibration date</h2><div class=\"plots\">";
  // Days since the first calibration in the store on x; one series per node.
  const std::string first =
      all.empty() ? "" : std::min_element(all.begin(), all.end(), [](const auto& a, const auto& b) {
                           return a.finished_utc < b.finished_utc;
                         })->finished_utc;
  for (const char* sensor : {"accel", "gyro"})
    for (const char* what : {"sensitivity", "offset"})
      for (int k = 0; k < 3; ++k) {
        reports::Plot p;
        p.title = fmt::format("{} {} {} (eq. 6, the linear method's)", sensor,
                              what == std::string("sensitivity") ? "S" : "O", kAxes[k]);
        p.x_label = "days since " + first.substr(0, 10);
        p.y_label = what == std::string("sensitivity") ? "counts per unit" : "counts";
        p.width = 520;
        p.height = 240;
        for (const auto& r : all) {
          const json l = linear_of(r);
          if (!l.contains(sensor) || l[sensor][what].size() != 3) continue;
          if (p.series.empty() || p.series.back().name != r.serial)
            p.series.push_back(reports::PlotSeries::line_with_markers(r.serial));
          p.series.back().points.push_back({days_between(first, r.finished_utc), l[sensor][what][k].get<double>()});
        }
        if (!p.series.empty()) h += reports::render_svg(p);
      }
  h += "</div></body></html>\n";
  return h;
}

}  // namespace

Runner add_fleet_command(CLI::App& app) {
  struct Args {
    StoreOptions store;
    FleetOptions fleet;
    std::string html;
    bool json = false;
  };
  auto a = std::make_shared<Args>();
  auto* cmd =
      app.add_subcommand("fleet", "every node in the store: latest outcome and age, nodes due, parameters that moved");
  add_store_options(cmd, a->store, false);
  cmd->add_option("--html", a->html,
                  "also write a page with the table and, per parameter, every node's value against "
                  "calibration date");
  cmd->add_flag("--json", a->json, "print one JSON object");
  cmd->add_option("--due-days", a->fleet.due_days, "a node is due when its latest calibration is older (days)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--max-change-pct", a->fleet.max_change_pct,
                  "S (eq. 6) moved more than this since the calibration before, in % (the datasheet's tolerance; "
                  "references files do not carry one yet)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--max-change-counts", a->fleet.max_change_counts, "O (eq. 6) moved more than this, in counts")
      ->check(CLI::PositiveNumber);
  return [a] {
    auto s = open_or_say(a->store);
    if (!s) return 1;
    auto all = s->store->all_records();
    if (!all) {
      spdlog::error("{}", all.error().message);
      return 1;
    }
    const auto nodes = fleet_nodes(*all, a->fleet, store::utc_now());
    // Each node's valid calibration with its files (the page shows its temperature coefficients).
    std::vector<store::NodeRecord> valid;
    if (!a->html.empty())
      for (const auto& n : nodes) {
        auto found = s->store->calibration_at(n.serial, store::utc_now(), calib::kRecommendedMethod);
        if (!found) {
          spdlog::error("{}", found.error().message);
          return 1;
        }
        if (*found) valid.push_back(std::move(**found));
      }
    if (!a->html.empty())
      if (auto w = write_output(a->html, fleet_html(s->store->database().describe(), *all, nodes, a->fleet, valid));
          !w) {
        spdlog::error("{}", w.error().message);
        return 1;
      }
    if (a->json) {
      json list = json::array();
      for (const auto& n : nodes)
        list.push_back({{"serial", n.serial},
                        {"latest", n.latest},
                        {"age_days", n.age_days},
                        {"outcome", n.outcome},
                        {"due", n.due},
                        {"withdrawn", n.withdrawn},
                        {"moved", n.moved}});
      std::cout << json{{"store", s->store->database().describe()}, {"nodes", list}}.dump() << "\n";
      return 0;
    }
    std::cout << fmt::format("fleet in {}: {} node{}\n", s->store->database().describe(), nodes.size(),
                             nodes.size() == 1 ? "" : "s");
    int due = 0;
    for (const auto& n : nodes) {
      due += n.due;
      std::cout << fmt::format("  {}  latest {} ({:.0f} days)  {}{}{}\n", n.serial, n.latest, n.age_days, n.outcome,
                               n.due ? "  DUE (" + n.why() + ")" : "",
                               n.moved.empty() ? "" : fmt::format("  moved: {}", fmt::join(n.moved, ", ")));
    }
    std::cout << fmt::format("{} due\n", due);
    if (!a->html.empty()) std::cerr << "wrote " << a->html << "\n";
    return 0;
  };
}

}  // namespace calbench::cli
