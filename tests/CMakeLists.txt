# One GoogleTest executable per module; integration tests run the real `sculptbench` binary.
# Executables defined outside the `if(NOT SCULPTBENCH_TSAN)` block are the concurrency tests: the
# test command also builds and runs them under ThreadSanitizer in build-tsan. One label each.

function(sb_add_test_executable name)
  cmake_parse_arguments(T "" "LABEL" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main GTest::gmock
                                        sb::warnings)
  target_compile_definitions(${name} PRIVATE
    SB_SCULPTBENCH_EXE="$<TARGET_FILE:sculptbench>"
    SB_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ${T_LABEL})
endfunction()

sb_add_test_executable(sb_tests_runtime
  SOURCES haptics/test_clock.cpp haptics/test_latest_value.cpp haptics/test_loop_runner.cpp
  LIBS sb::haptics
  LABEL runtime)

if(NOT SCULPTBENCH_TSAN)
  sb_add_test_executable(sb_tests_metaballs
    SOURCES metaballs/test_polygonise.cpp metaballs/test_skeleton.cpp metaballs/test_cube_table.cpp
    LIBS sb::modeling
    LABEL metaballs)
  sb_add_test_executable(sb_tests_metaballs_app
    SOURCES metaballs/test_metaball_session.cpp app/cli_runner.cpp
    LIBS sb::app
    LABEL metaballs)
  add_dependencies(sb_tests_metaballs_app sculptbench)
  sb_add_test_executable(sb_tests_sketch
    SOURCES metaballs/test_sketch_state_machine.cpp
    LIBS sb::sketch
    LABEL metaballs)
  sb_add_test_executable(sb_tests_haptics
    SOURCES haptics/test_force_guard.cpp haptics/test_haptic_loop.cpp haptics/test_sim_workstation.cpp haptics/test_posture.cpp haptics/test_recording.cpp haptics/test_proxy.cpp haptics/test_opengloves.cpp haptics/test_hid_map.cpp
    LIBS sb::haptics
    LABEL haptics)
  sb_add_test_executable(sb_tests_modeling
    SOURCES modeling/test_mesh_info.cpp modeling/test_mesh_io.cpp
    LIBS sb::modeling
    LABEL modeling)
  sb_add_test_executable(sb_tests_flow
    SOURCES flow/test_mutation.cpp flow/test_curvature.cpp flow/test_flow.cpp flow/test_grab.cpp
            flow/test_strokes.cpp flow/test_implicit.cpp flow/test_normal_diffusion.cpp
            flow/test_sampled_volume.cpp
            flow/test_collision.cpp flow/test_cut_paste.cpp
    LIBS sb::modeling
    LABEL flow)
  sb_add_test_executable(sb_tests_flow_cli
    SOURCES flow/test_cmd_flow.cpp app/cli_runner.cpp
    LIBS sb::modeling
    LABEL flow)
  add_dependencies(sb_tests_flow_cli sculptbench)
  sb_add_test_executable(sb_tests_calibration
    SOURCES calibration/test_calibration_file.cpp calibration/test_gravity_field.cpp
            calibration/test_registration.cpp calibration/test_sim_procedures.cpp
            calibration/test_rigid_fit.cpp
    LIBS sb::calibration
    LABEL calibration)
  sb_add_test_executable(sb_tests_app
    SOURCES app/test_calibrate.cpp app/test_cli.cpp app/cli_runner.cpp
    LIBS sb::modeling sb::calibration
    LABEL integration)
  add_dependencies(sb_tests_app sculptbench)
  sb_add_test_executable(sb_tests_cad
    SOURCES cad/test_surface_fit.cpp
    LIBS sb::cad
    LABEL cad)
  sb_add_test_executable(sb_tests_cad_cli
    SOURCES cad/test_nurbs_cli.cpp scraping/test_scrape_cli.cpp app/cli_runner.cpp
    LIBS sb::modeling
    LABEL cad)
  add_dependencies(sb_tests_cad_cli sculptbench)
  sb_add_test_executable(sb_tests_session
    SOURCES app/test_history.cpp app/test_session_store.cpp app/test_sketch_history.cpp
            app/test_sketch_tool.cpp
    LIBS sb::app
    LABEL session)
  sb_add_test_executable(sb_tests_flow_tool
    SOURCES app/test_flow_tool.cpp app/test_clay_strokes.cpp
    LIBS sb::app
    LABEL session)
  sb_add_test_executable(sb_tests_run
    SOURCES app/test_run.cpp app/test_render_support.cpp app/cli_runner.cpp
    LIBS sb::app
    LABEL integration)
  add_dependencies(sb_tests_run sculptbench)
  sb_add_test_executable(sb_tests_script
    SOURCES app/test_script.cpp app/test_script_sketch.cpp app/test_script_rake.cpp
            app/test_script_flow.cpp app/test_script_flow_edits.cpp app/cli_runner.cpp
    LIBS nlohmann_json::nlohmann_json
    LABEL integration)
  add_dependencies(sb_tests_script sculptbench)
  sb_add_test_executable(sb_tests_render
    SOURCES render/test_stereo_math.cpp render/test_render_geometry.cpp render/test_render_modes.cpp
            render/test_vk_context.cpp render/test_render_streaming.cpp
            render/test_render_window.cpp render/test_glyphs.cpp
    LIBS sb::render
    LABEL render)
  sb_add_test_executable(sb_tests_render_cli
    SOURCES render/test_render_cli.cpp app/cli_runner.cpp
    LIBS sb::render sb::stb
    LABEL render)
  add_dependencies(sb_tests_render_cli sculptbench)
  sb_add_test_executable(sb_tests_scraping
    SOURCES scraping/test_rake.cpp scraping/test_cutting_force.cpp scraping/test_removal.cpp
            scraping/test_sanding.cpp scraping/test_sweep.cpp
    LIBS sb::modeling
    LABEL scraping)
endif()
