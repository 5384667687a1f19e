// The report as one self-contained HTML page (inline SVG and CSS, no script,
// nothing fetched), as Markdown, and as CSV files.
#include <fmt/format.h>

#include <cmath>
#include <map>
#include <nlohmann/json.hpp>

#include "core/csv.hpp"
#include "reports/report.hpp"

namespace calbench::reports {

namespace {

const char* kStyle = R"(
body { font: 14px/1.45 "DejaVu Sans", Helvetica, Arial, sans-serif; color: #1b1b1b; margin: 24px auto; max-width: 1100px; padding: 0 16px; }
h1 { font-size: 22px; margin-bottom: 4px; } h2 { font-size: 18px; border-bottom: 2px solid #0072B2; padding-bottom: 3px; margin-top: 32px; }
h3 { font-size: 15px; margin: 18px 0 6px; }
.facts { color: #444; margin: 0 0 16px; padding: 0; list-style: none; } .facts li { display: inline; margin-right: 18px; }
table { border-collapse: collapse; margin: 6px 0 4px; font-size: 13px; }
th, td { border: 1px solid #c8c8c8; padding: 3px 8px; text-align: right; vertical-align: top; }
th { background: #eef3f8; } td:first-child, th:first-child { text-align: left; } td.t { text-align: left; }
td.action { background: #fde2dd; color: #8a1600; font-weight: bold; } td.advisory { background: #fff3cd; color: #5c4400; }
svg.swatch { vertical-align: -1px; margin-right: 4px; }
caption { caption-side: bottom; text-align: left; color: #555; font-size: 12px; padding-top: 3px; }
.summary { background: #f4f8f4; border-left: 4px solid #009E73; padding: 6px 10px; margin: 8px 0; }
.summary p { margin: 2px 0; }
.plots { display: flex; flex-wrap: wrap; gap: 12px; }
svg.plot { background: #fff; border: 1px solid #ddd; } svg .grid { stroke: #e4e4e4; } svg .zero { stroke: #999; }
svg .frame { fill: none; stroke: #888; } svg text { font: 11px "DejaVu Sans", Helvetica, Arial, sans-serif; fill: #222; }
svg .plot-title { font-weight: bold; font-size: 12px; } .plot-note { font-size: 12px; color: #555; margin: 2px 0 8px; }
details { margin: 6px 0; } summary { cursor: pointer; color: #0b5394; }
section.node { page-break-before: always; break-before: page; }
.print-only { display: none; }
@media print { body { margin: 0; max-width: none; } a { color: inherit; } details.screen { display: none; } .print-only { display: block; } }
)";

std::string table_body(const Table& t) {
  std::string o = fmt::format("<table data-table=\"{}\">", escape_html(t.id));
  if (!t.caption.empty()) o += fmt::format("<caption>{}</caption>", escape_html(t.caption));
  o += "<thead><tr>";
  for (const auto& c : t.columns) o += fmt::format("<th>{}</th>", escape_html(c));
  o += "</tr></thead>\n<tbody>\n";
  for (const auto& row : t.rows) {
    o += "<tr>";
    for (const auto& c : row) {
      std::string cls = c.value ? "" : "t";
      if (c.tone != CellTone::plain) {
        cls += cls.empty() ? "" : " ";
        cls += c.tone == CellTone::action ? "action" : "advisory";
      }
      const std::string content =
          c.method.empty() ? escape_html(c.text) : method_swatch_svg(c.method) + escape_html(c.text);
      const std::string method = c.method.empty() ? "" : fmt::format(" data-method=\"{}\"", escape_html(c.method));
      o += cls.empty() ? fmt::format("<td{}>{}</td>", method, content)
                       : fmt::format("<td class=\"{}\"{}>{}</td>", cls, method, content);
    }
    o += "</tr>\n";
  }
  o += "</tbody></table>\n";
  return o;
}

// Detail tables fold away on screen; printed, they are there in full (a
// closed <details> does not print its content).
std::string html_table(const Table& t, bool collapsed) {
  const std::string body = table_body(t);
  if (!collapsed) return fmt::format("<h3>{}</h3>\n{}", escape_html(t.title), body);
  return fmt::format(
      "<details class=\"screen\"><summary>{} ({} rows)</summary>\n{}</details>\n"
      "<div class=\"print-only\"><h3>{}</h3>\n{}</div>\n",
      escape_html(t.title), t.rows.size(), body, escape_html(t.title), body);
}

// Per-segment and per-node detail tables fold away on screen (and print in full).
bool detail(const Table& t) {
  return t.id == "accel_segments" || t.id == "gyro_segments" || t.id == "gyro_counts" || t.id == "fleet_values" ||
         t.id == "parameters" || t.id == "drift";
}

std::string md_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '|' || c == '\\' || c == '*' || c == '_' || c == '`' || c == '<' || c == '>' || c == '[' || c == ']')
      o += '\\';
    o += c == '\n' ? ' ' : c;
  }
  return o;
}

// Strings are appended, not chained with +: GCC 12 at -O3 misfires -Wrestrict on the
// chains (GCC bug 105329), and a Release build must not fail on it.
std::string md_table(const Table& t) {
  std::string o = fmt::format("**{}**\n\n|", md_escape(t.title));
  for (const auto& c : t.columns) o.append(" ").append(md_escape(c)).append(" |");
  o += "\n|";
  // Numbers right-aligned, text left (judged by the first row).
  for (std::size_t k = 0; k < t.columns.size(); ++k)
    o += !t.rows.empty() && k < t.rows[0].size() && t.rows[0][k].value ? " ---: |" : " --- |";
  o += "\n";
  for (const auto& row : t.rows) {
    o += "|";
    for (const auto& c : row) {
      const bool bold = c.tone == CellTone::action;
      o.append(bold ? " **" : " ").append(md_escape(c.text)).append(bold ? "** |" : " |");
    }
    o += "\n";
  }
  if (!t.caption.empty()) o += fmt::format("\n_{}_\n", md_escape(t.caption));
  return o + "\n";
}

}  // namespace

const char* report_stylesheet() {
  return kStyle;
}

std::string render_html(const Report& r) {
  std::string o = "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n";
  o += "<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; style-src 'unsafe-inline'; img-src "
       "data:\">\n";
  o += "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n";
  o += fmt::format("<title>{}</title>\n<style>{}</style>\n</head>\n<body>\n", escape_html(r.title), kStyle);
  o += fmt::format("<h1>{}</h1>\n<ul class=\"facts\">", escape_html(r.title));
  o += fmt::format("<li>from {}</li>", escape_html(r.source));
  for (const auto& f : r.facts) o += fmt::format("<li>{}</li>", escape_html(f));
  o += "</ul>\n";
  o += "<nav><strong>Nodes:</strong> ";
  for (std::size_t k = 0; k < r.nodes.size(); ++k)
    o += fmt::format("{}<a href=\"#node-{}\">{}</a>", k ? " · " : "", k + 1, escape_html(r.nodes[k].serial));
  o += "</nav>\n<section class=\"fleet\">\n<h2>Fleet</h2>\n";
  for (const auto& t : r.fleet_tables) o += html_table(t, detail(t));
  o += "<div class=\"plots\">\n";
  for (const auto& p : r.fleet_plots) o += "<div>" + render_svg(p) + "</div>\n";
  o += "</div>\n</section>\n";
  for (std::size_t k = 0; k < r.nodes.size(); ++k) {
    const auto& n = r.nodes[k];
    o += fmt::format("<section class=\"node\" id=\"node-{}\">\n<h2>Node {}</h2>\n", k + 1, escape_html(n.serial));
    o += fmt::format("<p class=\"facts\">model {} · firmware {}</p>\n", escape_html(n.model.empty() ? "-" : n.model),
                     escape_html(n.firmware.empty() ? "-" : n.firmware));
    o += "<div class=\"summary\">";
    for (const auto& s : n.summary) o += fmt::format("<p>{}</p>", escape_html(s));
    o += "</div>\n";
    // Each sensor's table, then its plots.
    std::vector<const Plot*> methods_plots;  // those without a table to follow, in order
    for (const auto& p : n.plots)
      if (p.follows.empty()) methods_plots.push_back(&p);
    std::size_t plot = 0;
    for (const auto& t : n.tables) {
      o += html_table(t, detail(t));
      if (t.id == "accel_methods" || t.id == "gyro_methods") {
        o += "<div class=\"plots\">\n";
        const std::size_t count = t.id == "accel_methods" ? 1 : methods_plots.size() - plot;
        for (std::size_t q = 0; q < count && plot < methods_plots.size(); ++q, ++plot)
          o += "<div>" + render_svg(*methods_plots[plot]) + "</div>\n";
        o += "</div>\n";
      }
      std::string after;
      for (const auto& p : n.plots)
        if (!p.follows.empty() && p.follows == t.title) after += "<div>" + render_svg(p) + "</div>\n";
      if (!after.empty()) o += "<div class=\"plots\">\n" + after + "</div>\n";
    }
    o += "</section>\n";
  }
  o += "<section class=\"to-do\">\n<h2>What to do with each node</h2>\n<ul>";
  for (const auto& line : r.to_do) o += fmt::format("<li>{}</li>", escape_html(line));
  o += "</ul>\n</section>\n</body>\n</html>\n";
  return o;
}

std::string render_markdown(const Report& r) {
  std::string o = fmt::format("# {}\n\n", md_escape(r.title));
  o += fmt::format("- from {}\n", md_escape(r.source));
  for (const auto& f : r.facts) o += fmt::format("- {}\n", md_escape(f));
  o += "\n## Fleet\n\n";
  for (const auto& t : r.fleet_tables) o += md_table(t);
  for (const auto& n : r.nodes) {
    o += fmt::format("## Node {}\n\nmodel {} · firmware {}\n\n", md_escape(n.serial),
                     md_escape(n.model.empty() ? "-" : n.model), md_escape(n.firmware.empty() ? "-" : n.firmware));
    for (const auto& s : n.summary) o += fmt::format("- {}\n", md_escape(s));
    o += "\n";
    for (const auto& t : n.tables)
      if (!detail(t) || t.id == "parameters") o += md_table(t);
  }
  o += "## What to do with each node\n\n";
  for (const auto& line : r.to_do) o += fmt::format("- {}\n", md_escape(line));
  o += "\n_Plots and per-segment tables are in the HTML report (`--html`) and the CSV files (`--csv`)._\n";
  return o;
}

namespace {
nlohmann::json table_json(const Table& t) {
  nlohmann::json rows = nlohmann::json::array();
  for (const auto& row : t.rows) {
    nlohmann::json cells = nlohmann::json::array();
    for (const auto& c : row)
      cells.push_back(c.value && std::isfinite(*c.value) ? nlohmann::json(*c.value)
                      : c.text == "-"                    ? nlohmann::json(nullptr)
                                                         : nlohmann::json(c.text));
    rows.push_back(cells);
  }
  return {{"id", t.id}, {"title", t.title}, {"columns", t.columns}, {"rows", rows}, {"caption", t.caption}};
}
}  // namespace

std::string render_json(const Report& r) {
  nlohmann::json fleet = nlohmann::json::array(), nodes = nlohmann::json::array();
  for (const auto& t : r.fleet_tables) fleet.push_back(table_json(t));
  for (const auto& n : r.nodes) {
    nlohmann::json tables = nlohmann::json::array();
    for (const auto& t : n.tables) tables.push_back(table_json(t));
    nodes.push_back({{"serial", n.serial},
                     {"model", n.model},
                     {"firmware", n.firmware},
                     {"summary", n.summary},
                     {"tables", tables}});
  }
  return nlohmann::json{{"title", r.title}, {"source", r.source}, {"facts", r.facts},
                        {"fleet", fleet},   {"nodes", nodes},     {"to_do", r.to_do}}
             .dump() +
         "\n";
}

std::vector<std::pair<std::string, std::string>> render_csv(const Report& r) {
  std::map<std::string, std::string> files;
  std::vector<std::string> order;
  auto emit = [&](const Table& t, const std::string* serial) {
    auto& f = files[t.id];
    if (f.empty()) {
      order.push_back(t.id);
      if (serial) f += "serial,";
      for (std::size_t k = 0; k < t.columns.size(); ++k) f.append(k ? "," : "").append(core::csv_field(t.columns[k]));
      f += "\n";
    }
    for (const auto& row : t.rows) {
      if (serial) f.append(core::csv_field(*serial)).append(",");
      for (std::size_t k = 0; k < row.size(); ++k)
        f.append(k ? "," : "")
            .append(row[k].value ? fmt::format("{:.17g}", *row[k].value)
                                 : core::csv_field(row[k].text == "-" ? "" : row[k].text));
      f += "\n";
    }
  };
  for (const auto& t : r.fleet_tables) emit(t, nullptr);
  for (const auto& n : r.nodes)
    for (const auto& t : n.tables) emit(t, &n.serial);
  std::vector<std::pair<std::string, std::string>> out;
  for (const auto& id : order) out.emplace_back(id + ".csv", files[id]);
  return out;
}

}  // namespace calbench::reports
