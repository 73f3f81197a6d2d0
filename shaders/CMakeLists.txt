# Shaders: GLSL compiled to SPIR-V at build time by glslangValidator, embedded as C arrays.
# Nothing generated is committed. config.h is shared by the shaders and the C++ side.
#   raymarch.comp.glsl  the ray marcher; modes dvr/mip/iso are specialization constants, so each
#                       mode is its own specialised pipeline. Built twice: atlas (page table +
#                       brick atlas, the portable path) and sparse (one sparse image per level).
#   meshlet_common.glsl  meshlet/page tables, vertex decoding and the cull test, shared by:
#   meshlet_cull.comp.glsl  portable path: per-meshlet frustum + normal-cone culling -> indirect draws
#   meshlet.vert.glsl / meshlet.frag.glsl  vertex pulling from resident pages; Phong head light
#   meshlet.task.glsl / meshlet.mesh.glsl  hardware path (VK_EXT_mesh_shader): the same cull in the
#                       task stage, one mesh workgroup per surviving meshlet; same fragment shader
set(SOKUDO_SHADER_OUT ${CMAKE_CURRENT_BINARY_DIR}/generated)
file(MAKE_DIRECTORY ${SOKUDO_SHADER_OUT})
set(sokudo_shader_headers)
function(sokudo_shader src variant defines)
  set(out ${SOKUDO_SHADER_OUT}/${variant}.spv.h)
  set(stage comp)
  set(env vulkan1.1)
  if(src MATCHES "\\.vert\\.glsl$")
    set(stage vert)
  elseif(src MATCHES "\\.frag\\.glsl$")
    set(stage frag)
  elseif(src MATCHES "\\.task\\.glsl$")
    set(stage task)
    set(env vulkan1.2)
  elseif(src MATCHES "\\.mesh\\.glsl$")
    set(stage mesh)
    set(env vulkan1.2)
  endif()
  add_custom_command(
    OUTPUT ${out}
    COMMAND Vulkan::glslangValidator -V --target-env ${env} -S ${stage} ${defines}
            -I${CMAKE_CURRENT_SOURCE_DIR} --vn ${variant}_spv -o ${out} ${CMAKE_CURRENT_SOURCE_DIR}/${src}
    DEPENDS ${src} config.h meshlet_common.glsl
    COMMENT "SPIR-V ${variant}" VERBATIM)
  set(sokudo_shader_headers ${sokudo_shader_headers} ${out} PARENT_SCOPE)
endfunction()
sokudo_shader(raymarch.comp.glsl raymarch_atlas "-DSOKUDO_SPARSE=0")
sokudo_shader(raymarch.comp.glsl raymarch_sparse "-DSOKUDO_SPARSE=1")
sokudo_shader(meshlet_cull.comp.glsl meshlet_cull "")
sokudo_shader(meshlet.vert.glsl meshlet_vert "")
sokudo_shader(meshlet.frag.glsl meshlet_frag "")
sokudo_shader(meshlet.task.glsl meshlet_task "")
sokudo_shader(meshlet.mesh.glsl meshlet_mesh "")
add_custom_target(sokudo_shaders DEPENDS ${sokudo_shader_headers})
add_library(sokudo_shader_blobs INTERFACE)
target_include_directories(sokudo_shader_blobs INTERFACE ${SOKUDO_SHADER_OUT} ${CMAKE_CURRENT_SOURCE_DIR})
add_dependencies(sokudo_shader_blobs sokudo_shaders)
