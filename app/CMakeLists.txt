# The `sculptbench` executable: command line, configuration, wiring of devices, calibration,
# loops, the interaction state machine, tools and renderer; sessions. It wires; it does not
# compute. sculptbench_app holds everything but main() so that tests can link it.
configure_file(version.h.in ${CMAKE_CURRENT_BINARY_DIR}/generated/app/version.h @ONLY)

# The sketching state machine alone (haptics postures in, modeling commands out), so that its
# tests need neither the renderer nor the rest of the app.
add_library(sculptbench_sketch STATIC sketch_state_machine.cpp)
add_library(sb::sketch ALIAS sculptbench_sketch)
target_include_directories(sculptbench_sketch PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(sculptbench_sketch PUBLIC sb::haptics sb::modeling PRIVATE sb::warnings)

add_library(sculptbench_app STATIC
  bench.cpp
  bench_calibration.cpp
  bench_flow.cpp
  bench_haptics.cpp
  bench_metaballs.cpp
  bench_render.cpp
  bench_runtime.cpp
  bench_scraping.cpp
  atomic_file.cpp
  cli_checks.cpp
  json_input.cpp
  history.cpp
  session_store.cpp
  calibration_support.cpp
  cmd_calibrate.cpp
  cmd_demo.cpp
  cmd_devices.cpp
  cmd_flow.cpp
  cmd_mesh.cpp
  cmd_run.cpp
  live_session.cpp
  cmd_nurbs.cpp
  cmd_scrape.cpp
  cmd_metaballs.cpp
  metaball_session.cpp
  cmd_script.cpp
  script.cpp
  script_session.cpp
  sketch_session.cpp
  sketch_view.cpp
  script_frames.cpp
  rake_tool.cpp
  clay_strokes.cpp
  sander_tool.cpp
  flow_edits.cpp
  flow_tool.cpp
  cmd_render.cpp
  demo_stereo.cpp
  device_config.cpp
  mesh_report.cpp
  render_support.cpp
)
add_library(sb::app ALIAS sculptbench_app)
# The demo finds the example scripts and models here unless --examples says otherwise.
target_compile_definitions(sculptbench_app PRIVATE SB_EXAMPLES_DIR="${PROJECT_SOURCE_DIR}/examples")
target_include_directories(sculptbench_app PUBLIC ${PROJECT_SOURCE_DIR}
                                                  ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(sculptbench_app
  PUBLIC sb::sketch sb::render sb::cad sb::modeling sb::calibration sb::haptics CLI11::CLI11 nlohmann_json::nlohmann_json
         spdlog::spdlog
  PRIVATE sb::warnings)

add_executable(sculptbench main.cpp)
target_link_libraries(sculptbench PRIVATE sculptbench_app sb::warnings)
set_target_properties(sculptbench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
