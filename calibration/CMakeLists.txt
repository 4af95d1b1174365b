# sculptbench_calibration: registration of the head and wrist trackers into the workbench frame,
# gravity-compensation force fields, calibration procedures and files. Uses haptics, never the
# other way round.
add_library(sculptbench_calibration STATIC
  calibration_file.cpp
  gravity_compensation.cpp
  gravity_field.cpp
  registration.cpp
  rigid_fit.cpp
  sim_procedures.cpp
)
add_library(sb::calibration ALIAS sculptbench_calibration)
target_include_directories(sculptbench_calibration PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(sculptbench_calibration
  PUBLIC sb::haptics Eigen3::Eigen
  PRIVATE nlohmann_json::nlohmann_json sb::warnings)
