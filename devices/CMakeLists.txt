# devices: drivers and their simulated twins. So far: the simulated node's
# sensor error model and synthetic recordings made from it.
add_library(calbench_devices sim/node_truth.cpp sim/synthetic_recording.cpp)
calbench_target_defaults(calbench_devices)
target_link_libraries(calbench_devices PUBLIC calbench_calib)
