# sculptbench_render: Vulkan. Device selection (lavapipe included), offscreen targets and the
# GLFW window, stereo views (workbench off-axis, HMD per-eye, monitor), multiview passes, mesh
# streaming, overlays, image read-back. Knows nothing of modeling/ or haptics/: it speaks GLM and
# plain float arrays (render/scene.h); app/ converts at its one boundary.
add_library(sculptbench_render STATIC
  glyphs.cpp
  image.cpp
  scene.cpp
  stereo_math.cpp
  stereo_renderer.cpp
  text_overlay.cpp
  vk_context.cpp
  window.cpp
)
add_library(sb::render ALIAS sculptbench_render)
target_include_directories(sculptbench_render PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(sculptbench_render
  PUBLIC Vulkan::Vulkan glm::glm
  PRIVATE glfw sb::stb sb::shaders sb::warnings)
