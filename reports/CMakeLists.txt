# reports: method comparison per device. Reads fits; never talks to a device.
add_library(calbench_reports comparison.cpp)
calbench_target_defaults(calbench_reports)
target_link_libraries(calbench_reports PUBLIC calbench_calib)
