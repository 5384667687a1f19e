# Settings every target of ours gets: warnings on our code (-Werror only with
# CALBENCH_WERROR=ON, as CI builds: a user's compiler must not fail a build on
# a warning it newly has; dependencies' headers are SYSTEM by their imported targets),
# optional sanitizers, and the repository root as include root so includes read
# "calib/fit_result.hpp".
function(calbench_target_defaults target)
  target_compile_options(${target} PRIVATE -Wall -Wextra)
  if(CALBENCH_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
    # GCC 12 reports -Wrestrict for std::string operator+ chains at -O2/-O3 where
    # there is no overlap (GCC bug 105329, fixed in 13): a false positive on
    # idiomatic code, silenced here rather than rewriting every concatenation.
    target_compile_options(${target} PRIVATE -Wno-restrict)
  endif()
  target_include_directories(${target} PUBLIC ${PROJECT_SOURCE_DIR})
  if(CALBENCH_SANITIZE)
    target_compile_options(${target} PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer
                                             -fno-sanitize-recover=undefined)
    # Eigen stops trusting malloc's alignment under ASan and switches to its
    # own aligned allocator; libceres.a (built without ASan) does not. Both
    # instantiate the same Eigen templates, so the linker mixes them and memory
    # allocated one way is freed the other. Keep our build on malloc, as Ceres.
    target_compile_definitions(${target} PUBLIC EIGEN_MALLOC_ALREADY_ALIGNED=1)
    target_link_options(${target} PUBLIC -fsanitize=address,undefined)
  endif()
  if(CALBENCH_FUZZ)
    # Coverage for libFuzzer in every library a harness links; the harness adds -fsanitize=fuzzer.
    target_compile_options(${target} PRIVATE -fsanitize=fuzzer-no-link)
  endif()
endfunction()

# A module (core/module.hpp): libcalbench_NAME.so from `entry` (the file that
# exports calbench_NAME_api) and the static libraries it links, built into the
# build tree's modules/ and installed in libexec/calbench beside nothing else.
# The calbench binary depends on every module, so a build of it builds them.
function(calbench_module name entry)
  add_library(calbench_${name} MODULE ${entry})
  calbench_target_defaults(calbench_${name})
  target_link_libraries(calbench_${name} PRIVATE ${ARGN})
  set_target_properties(calbench_${name} PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/modules)
  set_property(GLOBAL APPEND PROPERTY CALBENCH_MODULES calbench_${name})
  install(TARGETS calbench_${name} LIBRARY DESTINATION ${CALBENCH_INSTALL_MODULEDIR})
endfunction()
