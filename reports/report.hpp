#pragma once
// A report: tables and plots built once from a ReportInput, then rendered as
// one self-contained HTML page, Markdown, or a folder of CSV files.
//
// Per node: the accelerometer table laid out like the paper's Table 1 with
// the angle error against the reference angle per method; the gyroscope's
// rate errors at the held-out rates per method (Figure 5) and its counts
// against rate with each method's line; the integration drift of rotation
// runs against time (Figure 6); the recommendation and why; the recommended
// models' parameters with uncertainty; the procedure's verdicts. First, the
// fleet: every node, its parameters' spread against the datasheet, outliers.
// Last, what to do with each node: flash its SERIAL.calib.json, recalibrate or
// reject it (calib/node_decision.hpp).
//
// Numbers are formatted as `calbench compare` prints them; CSV cells carry
// full precision.
#include <optional>
#include <string>
#include <vector>

#include "reports/fleet.hpp"
#include "reports/report_input.hpp"
#include "reports/svg_plot.hpp"

namespace calbench::reports {

// How a cell draws the eye: red is for what needs action (a FAIL, a node to reject or
// recalibrate); amber for an advisory the technician should read (a node that PASSed
// with a parameter far off the datasheet); nothing else is coloured.
enum class CellTone { plain, advisory, action };

struct Cell {
  std::string text;
  std::optional<double> value;  // the number behind the text, for CSV
  CellTone tone = CellTone::plain;
  std::string method;  // a method's name: the cell shows the method's plot marker before it
};

struct Table {
  std::string id;  // CSV file stem; tables with one id across nodes share one file
  std::string title;
  std::vector<std::string> columns;
  std::vector<std::vector<Cell>> rows;
  std::string caption;
};

struct NodeSection {
  std::string serial, model, firmware;
  std::vector<std::string> summary;  // recommendation lines
  std::vector<Table> tables;
  std::vector<Plot> plots;
};

struct Report {
  std::string title, source;
  std::vector<std::string> facts;  // procedure, bench, created, software
  std::vector<Table> fleet_tables;
  std::vector<Plot> fleet_plots;
  std::vector<NodeSection> nodes;
  std::vector<std::string> to_do;  // the closing lines: per node, flash / recalibrate / reject
};

Report build_report(const ReportInput& input, const Fleet& fleet);
// The fleet and the report of `input`; a comparison whose fields are not of
// the types calbench writes (edited by hand, written by a newer release) is an
// integrity error naming the folder rather than a crash.
Expected<Report> build_report_checked(const ReportInput& input, const FleetOptions& options);

std::string render_html(const Report& report);
std::string render_markdown(const Report& report);
// The tables as one JSON object (cells: the number behind a cell where it has
// one, else its text), the per-node summaries and what to do with each node.
std::string render_json(const Report& report);
// One CSV per table id (file name, content); rows of per-node tables are led
// by the node's serial. The caller writes them (atomically).
std::vector<std::pair<std::string, std::string>> render_csv(const Report& report);

}  // namespace calbench::reports
