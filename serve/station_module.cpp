// libcalbench_station.so's entry (core/module.hpp): `calbench serve`.
#include "serve/station_api.hpp"

extern "C" __attribute__((visibility("default"))) const void* calbench_station_api() {
  static const calbench::serve::StationApi api{.serve = calbench::serve::serve_station};
  return &api;
}
