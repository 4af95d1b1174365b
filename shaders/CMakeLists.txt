# GLSL sources compiled to SPIR-V by glslangValidator at build time. Each variant becomes a
# generated header holding a uint32_t array (glslangValidator --vn), which render/ embeds, so the
# library needs no shader files at run time. Link sb::shaders to get the include path and the
# build-order dependency.
set(SB_SHADER_OUT ${CMAKE_CURRENT_BINARY_DIR}/generated)
set(SB_SHADER_HEADERS "")

# sb_compile_shader(SOURCE VARIABLE [glslangValidator options such as -DNAME])
function(sb_compile_shader src var)
  set(out ${SB_SHADER_OUT}/shaders/${var}.h)
  add_custom_command(
    OUTPUT ${out}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${SB_SHADER_OUT}/shaders
    COMMAND ${SB_GLSLANG_VALIDATOR} -V --target-env vulkan1.2 ${ARGN} --vn ${var} -o ${out}
            ${CMAKE_CURRENT_SOURCE_DIR}/${src}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${src}
    COMMENT "glslangValidator ${src} -> ${var}"
    VERBATIM)
  set(SB_SHADER_HEADERS ${SB_SHADER_HEADERS} ${out} PARENT_SCOPE)
endfunction()

# Both eyes in one pass (VK_KHR_multiview: the eye is gl_ViewIndex) and the two-pass fallback
# (the eye is a push constant).
sb_compile_shader(scene.vert sb_spv_scene_vert_multiview -DSB_MULTIVIEW=1)
sb_compile_shader(scene.vert sb_spv_scene_vert_twopass)
sb_compile_shader(scene.frag sb_spv_scene_frag)

add_custom_target(sb_shaders_compile DEPENDS ${SB_SHADER_HEADERS})
add_library(sb_shaders INTERFACE)
target_include_directories(sb_shaders INTERFACE ${SB_SHADER_OUT})
add_dependencies(sb_shaders sb_shaders_compile)
add_library(sb::shaders ALIAS sb_shaders)
