# Every third-party dependency of Sculptbench, found in one place.
#
# Each is a Debian 12 package. A missing one stops configuration with a message that names the
# package to install (./sculptbench.sh installs all of them).

include_guard(GLOBAL)
find_package(PkgConfig REQUIRED)

function(sb_missing what debian_package)
  message(FATAL_ERROR
    "Sculptbench needs ${what}, which was not found.\n"
    "Install it with:  apt-get install ${debian_package}\n"
    "(or run ./sculptbench.sh test, which installs every missing package).")
endfunction()

macro(sb_find_package name debian_package)
  find_package(${name} ${ARGN} QUIET)
  if(NOT ${name}_FOUND)
    sb_missing("${name}" "${debian_package}")
  endif()
endmacro()

macro(sb_pkg_config prefix module debian_package)
  pkg_check_modules(${prefix} QUIET IMPORTED_TARGET ${module})
  if(NOT ${prefix}_FOUND)
    sb_missing("pkg-config module '${module}'" "${debian_package}")
  endif()
endmacro()

sb_find_package(Threads "libc6-dev")
sb_find_package(Vulkan "libvulkan-dev")
sb_find_package(glfw3 "libglfw3-dev")
sb_find_package(glm "libglm-dev")
sb_find_package(OpenMesh "libopenmesh-dev")
sb_find_package(Eigen3 "libeigen3-dev" 3.4 NO_MODULE)
sb_find_package(CLI11 "libcli11-dev")
sb_find_package(spdlog "libspdlog-dev")
sb_find_package(nlohmann_json "nlohmann-json3-dev")
sb_find_package(GTest "libgtest-dev")
sb_find_package(benchmark "libbenchmark-dev")
sb_pkg_config(HIDAPI hidapi-hidraw "libhidapi-dev")
sb_pkg_config(SERIALPORT libserialport "libserialport-dev")
sb_pkg_config(STB stb "libstb-dev")

find_program(SB_GLSLANG_VALIDATOR glslangValidator)
if(NOT SB_GLSLANG_VALIDATOR)
  sb_missing("glslangValidator (GLSL to SPIR-V compiler)" "glslang-tools")
endif()

# OpenMesh's exported targets carry no usage requirements beyond the include path; give them one
# name to link against.
if(NOT TARGET sb::openmesh)
  add_library(sb_openmesh INTERFACE)
  target_link_libraries(sb_openmesh INTERFACE OpenMeshCore)
  # OpenMesh's headers use M_PI and friends.
  target_compile_definitions(sb_openmesh INTERFACE _USE_MATH_DEFINES)
  add_library(sb::openmesh ALIAS sb_openmesh)
endif()

if(NOT TARGET sb::stb)
  add_library(sb_stb INTERFACE)
  target_include_directories(sb_stb SYSTEM INTERFACE ${STB_INCLUDE_DIRS})
  add_library(sb::stb ALIAS sb_stb)
endif()

# OpenCASCADE's data exchange (STEP and IGES) for the NURBS surface export. Its CMake package
# lists libtbb.so among its targets' link dependencies, which only libtbb-dev provides, so the
# few libraries used are found one by one instead (their shared objects bring their own).
if(NOT TARGET sb::occt)
  find_path(SB_OCCT_INCLUDE_DIR Standard.hxx PATH_SUFFIXES opencascade)
  if(NOT SB_OCCT_INCLUDE_DIR)
    sb_missing("OpenCASCADE headers" "libocct-data-exchange-dev")
  endif()
  add_library(sb_occt INTERFACE)
  target_include_directories(sb_occt SYSTEM INTERFACE ${SB_OCCT_INCLUDE_DIR})
  foreach(lib TKSTEP TKIGES TKXSBase TKBRep TKTopAlgo TKGeomAlgo TKGeomBase TKG3d TKG2d TKMath
              TKernel)
    find_library(SB_OCCT_${lib} ${lib})
    if(NOT SB_OCCT_${lib})
      sb_missing("OpenCASCADE library ${lib}" "libocct-data-exchange-dev")
    endif()
    target_link_libraries(sb_occt INTERFACE ${SB_OCCT_${lib}})
  endforeach()
  add_library(sb::occt ALIAS sb_occt)
endif()
