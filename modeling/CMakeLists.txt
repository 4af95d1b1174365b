# sculptbench_modeling: geometry and physics, no threads, no devices. Meshes and mesh files,
# metaballs and skeletons, surface flow, clay scraping, dynamic B-splines; each tool's force law
# as a pure function of an immutable snapshot. Knows nothing of render/ or haptics/.
add_library(sculptbench_modeling STATIC
  mesh/mesh_info.cpp
  mesh/mesh_io.cpp
  mesh/mesh_scan.cpp
  mesh/primitives.cpp
  metaballs/field.cpp
  metaballs/cube_table.cpp
  metaballs/expansion.cpp
  metaballs/polygonise.cpp
  metaballs/sums.cpp
  metaballs/work_pool.cpp
  metaballs/skeleton.cpp
  flow/vertex_grid.cpp
  flow/mutation.cpp
  flow/curvature.cpp
  flow/flow.cpp
  flow/grab.cpp
  flow/shape_flow.cpp
  flow/strokes.cpp
  flow/implicit.cpp
  flow/collision.cpp
  flow/merge.cpp
  flow/normal_diffusion.cpp
  flow/sampled_volume.cpp
  flow/cut_paste.cpp
  scraping/rake.cpp
  scraping/height_patch.cpp
  scraping/cutting_force.cpp
  scraping/removal.cpp
  scraping/sanding.cpp
  scraping/sweep.cpp
)
add_library(sb::modeling ALIAS sculptbench_modeling)
target_include_directories(sculptbench_modeling PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(sculptbench_modeling
  PUBLIC Eigen3::Eigen sb::openmesh
  PRIVATE sb::warnings)
# The metaball polygoniser runs its blocks on worker threads (std::thread) inside one call.
target_link_libraries(sculptbench_modeling PRIVATE Threads::Threads)
# Rake template files (scraping/rake.cpp) are JSON, read as the calibration files are.
target_link_libraries(sculptbench_modeling PRIVATE nlohmann_json::nlohmann_json)

# sculptbench_cad: high-quality surface out (B-spline fit of a mesh region, STEP and IGES through
# OpenCASCADE). Its own library so that only what exports CAD files links OpenCASCADE.
add_library(sculptbench_cad STATIC cad/surface_fit.cpp)
add_library(sb::cad ALIAS sculptbench_cad)
target_include_directories(sculptbench_cad PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(sculptbench_cad PUBLIC sb::modeling PRIVATE sb::occt sb::warnings)
