# core: what every layer uses and nothing domain-specific — errors, the YAML
# field reader, CSV quoting, SHA-256, atomic files, the clock, the version.
add_library(calbench_core error.cpp yaml_fields.cpp csv.cpp sha256.cpp atomic_file.cpp clock.cpp version.cpp who.cpp
  read_file.cpp text.cpp text_lines.cpp file_name.cpp json_fields.cpp process_lock.cpp did_you_mean.cpp module.cpp heap.cpp shared_library.cpp)
calbench_target_defaults(calbench_core)
target_compile_definitions(calbench_core PRIVATE CALBENCH_VERSION="${PROJECT_VERSION}"
  CALBENCH_MODULE_RELDIR="${CALBENCH_MODULE_RELDIR}" CALBENCH_BUILD_MODULE_DIR="${PROJECT_BINARY_DIR}/modules")
target_link_libraries(calbench_core PUBLIC tl::expected fmt::fmt yaml-cpp nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE PkgConfig::NETTLE ${CMAKE_DL_LIBS})
