# formats/: the .sok archive (reader shared by tools and player; writer used by tools) and every
# input/output file format. Links no Vulkan and no GLFW: the check below fails the configure step
# if one of them ever becomes a dependency.
add_library(sokudo_formats STATIC
  status.cpp
  file_name.cpp
  dtype.cpp
  checksum.cpp
  brick_codec.cpp
  archive_reader.cpp
  archive_writer.cpp
  atomic_file.cpp
  archive_copy.cpp
  mesh_format.cpp
  gz_stream.cpp
  polygon_triangulator.cpp
  mesh_reader_registry.cpp
  obj_reader.cpp
  ply_reader.cpp
  stl_reader.cpp
  volume_writers.cpp
  volume_reader_registry.cpp
  raw_reader.cpp
  hdf5_reader.cpp
  hdf5_chunks.cpp
  nifti_reader.cpp
  tiff_reader.cpp
  nifti_writer.cpp
)
add_dependencies(sokudo_formats sokudo_layering)  # a wrong include stops the build first
target_include_directories(sokudo_formats PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(sokudo_formats
  PUBLIC Threads::Threads
  PRIVATE sokudo_warnings sokudo_sanitize zstd::libzstd_shared PkgConfig::XXHASH
          hdf5::hdf5 sokudo_nifti TIFF::TIFF ZLIB::ZLIB PkgConfig::LIBDEFLATE TBB::tbb)
target_link_libraries(sokudo_formats PUBLIC sokudo_sanitize)

# OpenVDB costs ~9 s and ~450 MB per translation unit: its files live in their own library.
add_library(sokudo_formats_vdb STATIC
  vdb_file_check.cpp
  vdb_reader.cpp
  vdb_writer.cpp
)
# vdb_file_check.cpp decompresses internal-node values as libopenvdb will (zlib, blosc).
find_path(SOKUDO_BLOSC_INCLUDE_DIR blosc.h REQUIRED)
find_library(SOKUDO_BLOSC_LIBRARY blosc REQUIRED)
target_include_directories(sokudo_formats_vdb PRIVATE ${SOKUDO_BLOSC_INCLUDE_DIR})
target_link_libraries(sokudo_formats_vdb PUBLIC sokudo_formats PRIVATE sokudo_warnings OpenVDB::openvdb ZLIB::ZLIB
                      ${SOKUDO_BLOSC_LIBRARY})
target_link_libraries(sokudo_formats PUBLIC sokudo_formats_vdb)

# Layering: formats/ must never reach Vulkan or GLFW.
foreach(tgt sokudo_formats sokudo_formats_vdb)
  get_target_property(deps ${tgt} LINK_LIBRARIES)
  foreach(d IN LISTS deps)
    if(d MATCHES "Vulkan|glfw|glslang")
      message(FATAL_ERROR "${tgt} links ${d}: formats/ must not depend on Vulkan or GLFW")
    endif()
  endforeach()
endforeach()
