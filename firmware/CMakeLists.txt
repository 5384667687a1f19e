# The node kit (C99, docs/firmware.md) built for the host: the library the tests drive against the
# host's own protocol code. The Cortex-M builds are firmware/build-targets' (arm-none-eabi-gcc).
add_library(calbench_node_kit STATIC src/encode.c src/node.c src/uart.c src/calibration.c)
# Each file compiled alone, as a firmware build compiles them (a unity batch would join their statics).
set_target_properties(calbench_node_kit PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF
                                                   UNITY_BUILD OFF)
target_include_directories(calbench_node_kit PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_options(calbench_node_kit PRIVATE -Wall -Wextra -Wpedantic -Wconversion)
if(CALBENCH_WERROR)
  target_compile_options(calbench_node_kit PRIVATE -Werror)
endif()
# Under the sanitizers too, where the C compiler is the C++ one's kind (one runtime in a link).
if(CALBENCH_SANITIZE AND CMAKE_C_COMPILER_ID STREQUAL CMAKE_CXX_COMPILER_ID)
  target_compile_options(calbench_node_kit PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer
                                                   -fno-sanitize-recover=undefined)
endif()
# Coverage for the fuzzer (fuzz/fuzz_node_kit.cpp: the kit against a hostile host).
if(CALBENCH_FUZZ)
  target_compile_options(calbench_node_kit PRIVATE -fsanitize=fuzzer-no-link)
endif()
