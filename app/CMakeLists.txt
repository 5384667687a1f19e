# app: the calbench binary, a shim over the libraries (bench's commands, serve's).
add_executable(calbench main.cpp)
calbench_target_defaults(calbench)
target_link_libraries(calbench PRIVATE calbench_bench calbench_serve)
set_target_properties(calbench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
