# serve: `calbench serve`, the station page over HTTP (libmicrohttpd's event loop), above bench.
# The page's files (web/) are compiled in as raw strings: the binary serves
# them with nothing beside it.
set(CALBENCH_WEB_ASSETS index.html app.js app.css)
foreach(asset IN LISTS CALBENCH_WEB_ASSETS)
  file(READ ${CMAKE_CURRENT_SOURCE_DIR}/web/${asset} content)
  string(MAKE_C_IDENTIFIER ${asset} id)
  set(CALBENCH_WEB_${id} "${content}")
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS web/${asset})
endforeach()
configure_file(page_assets.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/page_assets.cpp @ONLY)

add_library(calbench_serve security.cpp event_hub.cpp web_operator.cpp allowed_files.cpp station.cpp
  event_loop_server.cpp http_server.cpp serve_main.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/page_assets.cpp)
calbench_target_defaults(calbench_serve)
target_link_libraries(calbench_serve PUBLIC calbench_bench PkgConfig::MHD OpenSSL::Crypto)
# The module `calbench serve` loads (station_api.hpp): the HTTP stack is loaded by serve alone.
calbench_module(station station_module.cpp calbench_serve)
