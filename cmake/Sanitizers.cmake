# Sanitizer builds. SCULPTBENCH_TSAN builds everything with ThreadSanitizer; the test command
# builds it in its own folder (build-tsan) and runs the concurrency tests there.
include_guard(GLOBAL)

if(SCULPTBENCH_TSAN AND SCULPTBENCH_ASAN)
  message(FATAL_ERROR "SCULPTBENCH_TSAN and SCULPTBENCH_ASAN cannot be combined")
endif()
if(SCULPTBENCH_TSAN)
  add_compile_options(-fsanitize=thread -g -O1)
  add_link_options(-fsanitize=thread)
endif()
if(SCULPTBENCH_ASAN)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined)
endif()
