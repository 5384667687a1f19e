# Settings every target of ours gets: warnings as errors on our code only
# (dependencies' headers are included as SYSTEM by their imported targets),
# optional sanitizers, and the repository root as include root so includes read
# "calib/fit_result.hpp".
function(calbench_target_defaults target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Werror)
  target_include_directories(${target} PUBLIC ${PROJECT_SOURCE_DIR})
  if(CALBENCH_SANITIZE)
    target_compile_options(${target} PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer
                                             -fno-sanitize-recover=undefined)
    target_link_options(${target} PUBLIC -fsanitize=address,undefined)
  endif()
endfunction()
