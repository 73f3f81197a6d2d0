# tools/: conversion algorithms (sokudo_tools) and the `sokudo` CLI. Uses formats/ only; never
# Vulkan or GLFW, so it builds and runs on cluster nodes without a GPU stack.
add_library(sokudo_tools STATIC
  value_mapping.cpp
  value_table.cpp
  value_mapper.cpp
  stage_times.cpp
  value_histogram.cpp
  brick_classifier.cpp
  lod_pyramid.cpp
  lod_schedule.cpp
  slab_stream.h
  volume_engine.cpp
  volume_tiles.cpp
  volume_converter.cpp
  payload_sharing.cpp
  distributed_converter.cpp
  archive_summary.cpp
  archive_verify.cpp
  mesh_summary.cpp
  mesh_verify.cpp
  meshlet_builder.cpp
  crease_normals.cpp
  vertex_welder.cpp
  mesh_converter.cpp
  cell_spill.cpp
  mesh_out_of_core.cpp
  progress.cpp
  zarr_export_plan.cpp
  zarr_brick_chunks.cpp
  zarr_file_writer.cpp
  zarr_export_files.cpp
  zarr_export.cpp
  zarr_store_view.cpp
  bdv_xml.cpp
)
# The per-voxel kernels: -O3 lets GCC vectorise their compare-and-count and min/max loops.
set_source_files_properties(value_mapping.cpp value_table.cpp brick_classifier.cpp lod_pyramid.cpp PROPERTIES COMPILE_OPTIONS "$<$<CONFIG:Release,RelWithDebInfo>:-O3>")
target_include_directories(sokudo_tools PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(sokudo_tools PUBLIC sokudo_io TBB::tbb nlohmann_json::nlohmann_json PRIVATE sokudo_warnings meshoptimizer::meshoptimizer)

add_executable(sokudo
  cli_main.cpp
  cmd_volume.cpp
  cmd_info.cpp
  cmd_verify.cpp
  cmd_extract.cpp
  cmd_mesh.cpp
  cmd_export.cpp
  cmd_serve.cpp
  zarr_http_server.cpp
  mesh_extract.cpp
)
target_compile_definitions(sokudo PRIVATE SOKUDO_VERSION="${PROJECT_VERSION}")
target_link_libraries(sokudo PRIVATE sokudo_tools CLI11::CLI11 sokudo_warnings PkgConfig::MHD)
# MPI only in the binary, and only when found: the split converter itself talks through
# tools/process_group.h and builds everywhere.
if(MPI_C_FOUND)
  target_sources(sokudo PRIVATE mpi_process_group.cpp)
  target_link_libraries(sokudo PRIVATE MPI::MPI_C)
  set(SOKUDO_HAVE_MPI ON PARENT_SCOPE)
else()
  target_sources(sokudo PRIVATE process_group_none.cpp)
  set(SOKUDO_HAVE_MPI OFF PARENT_SCOPE)
endif()

get_target_property(tool_deps sokudo_tools LINK_LIBRARIES)
foreach(d IN LISTS tool_deps)
  if(d MATCHES "Vulkan|glfw|glslang")
    message(FATAL_ERROR "sokudo_tools links ${d}: tools/ must not depend on Vulkan or GLFW")
  endif()
endforeach()
