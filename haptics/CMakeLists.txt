# sculptbench_haptics: device interfaces and drivers, the real-time loop, the force guard,
# posture recognition, and the runtime core (clocks, loop runner, wait-free exchanges).
add_library(sculptbench_haptics STATIC
  runtime/clock.cpp
  runtime/loop_runner.cpp
  runtime/period_stats.cpp
  devices/devices.cpp
  force_guard.cpp
  haptic_loop.cpp
  posture.cpp
  recording/recording.cpp
  hid/enumerate.cpp
  hid/hid_device.cpp
  hid/hid_map.cpp
  opengloves/alpha_encoding.cpp
  opengloves/opengloves_glove.cpp
  render/proxy.cpp
  render/triangle_bvh.cpp
  sim/arm_dynamics.cpp
  sim/hand_postures.cpp
  sim/sim_workstation.cpp
)
add_library(sb::haptics ALIAS sculptbench_haptics)
target_include_directories(sculptbench_haptics PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(sculptbench_haptics
  PUBLIC Eigen3::Eigen Threads::Threads
  PRIVATE sb::warnings PkgConfig::SERIALPORT PkgConfig::HIDAPI)
