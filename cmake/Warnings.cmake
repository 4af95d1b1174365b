# One warnings target shared by every Sculptbench target. SCULPTBENCH_WERROR (on in CI) turns
# warnings into errors.
include_guard(GLOBAL)

add_library(sb_warnings INTERFACE)
add_library(sb::warnings ALIAS sb_warnings)
target_compile_options(sb_warnings INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wold-style-cast -Wcast-align
  -Woverloaded-virtual -Wdouble-promotion -Wformat=2 -Wimplicit-fallthrough
  -Wmisleading-indentation -Wduplicated-cond -Wlogical-op)
# g++ 12 at -O3 reports maybe-uninitialized inside libstdc++ for OpenMesh's default-constructed
# vector properties (and -Wrestrict inside std::string concatenation, GCC bug 105329): both are
# false positives in system headers that inlining drags into our files.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  target_compile_options(sb_warnings INTERFACE -Wno-maybe-uninitialized -Wno-restrict)
endif()
if(SCULPTBENCH_WERROR)
  target_compile_options(sb_warnings INTERFACE -Werror)
endif()
