# reports: method comparison per device, the report (HTML, Markdown, CSV), the fleet view. Reads fits; never talks to a device.
add_library(calbench_reports series_style.cpp comparison.cpp report_input.cpp fleet.cpp svg_plot.cpp report_build.cpp report_thermal.cpp report_noise.cpp report_render.cpp)
calbench_target_defaults(calbench_reports)
target_link_libraries(calbench_reports PUBLIC calbench_calib)
