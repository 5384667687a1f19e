# devices: drivers (pure protocol parts apart from the drivers) and their
# simulated twins.
add_library(calbench_devices
  modbus/frame.cpp modbus/port.cpp modbus/profile.cpp modbus/client.cpp
  nodes/protocol.cpp nodes/calibration_record.cpp nodes/node_calibration.cpp nodes/time_sync.cpp nodes/node_stream.cpp nodes/capture.cpp nodes/usb_link.cpp
  nodes/serial/mavlink2.cpp nodes/serial/calbench_uart.cpp nodes/serial/witmotion.cpp nodes/serial/text_lines.cpp nodes/serial/node_profile.cpp nodes/serial/serial_port.cpp nodes/serial/clock_translation.cpp nodes/serial/serial_node_stream.cpp nodes/serial/uart_node_link.cpp
  instruments/register_reader.cpp instruments/inclinometer.cpp instruments/turntable.cpp instruments/chamber.cpp
  sim/node_truth.cpp sim/synthetic_recording.cpp sim/instruments.cpp sim/modbus_server.cpp sim/sim_node.cpp sim/sim_serial_node.cpp sim/pty_serial_node.cpp sim/noise_truth.cpp sim/sim_grbl.cpp sim/raw_pty.cpp
  grbl/protocol.cpp grbl/grbl_axis.cpp)
calbench_target_defaults(calbench_devices)
target_link_libraries(calbench_devices PUBLIC calbench_calib PkgConfig::LIBMODBUS PkgConfig::LIBUSB util Threads::Threads)
