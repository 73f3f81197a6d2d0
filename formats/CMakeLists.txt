# formats/: two layers, one target each, linked one way (docs/architecture.md "Layers and targets"):
#   formats/archive/  sokudo_archive   the .sok archive: format, reader (shared with the player),
#                                      writer, codecs, checksums, and the basics under them (Status,
#                                      dtypes, atomic publication). The player links this alone.
#   formats/io/       sokudo_io        the input/output file formats (HDF5, NIfTI, TIFF, raw, OBJ,
#                                      PLY, STL, OpenVDB, Zarr/OME-NGFF): readers and writers that only
#                                      tools/ link.
#                     sokudo_vdb       OpenVDB input and output, a module sokudo_io loads on first use
#                                      (formats/io/vdb_module.h: libopenvdb costs ~40 ms at start).
# sokudo_io -> sokudo_archive, sokudo_vdb -> sokudo_archive; nothing links back. None of them links
# Vulkan or GLFW: the check below fails the configure step if one of them ever does.
add_library(sokudo_archive STATIC
  archive/status.cpp
  archive/file_name.cpp
  archive/dtype.cpp
  archive/checksum.cpp
  archive/brick_codec.cpp
  archive/archive_reader.cpp
  archive/archive_writer.cpp
  archive/atomic_file.cpp
  archive/file_io.cpp
  archive/archive_copy.cpp
  archive/mesh_format.cpp
  archive/volume_view.cpp
  archive/brick_directory.cpp
  archive/directory_builder.cpp
  archive/mesh_view.cpp
)
add_dependencies(sokudo_archive sokudo_layering)  # a wrong include stops the build first
target_include_directories(sokudo_archive PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(sokudo_archive
  PUBLIC Threads::Threads sokudo_sanitize
  PRIVATE sokudo_warnings zstd::libzstd_shared PkgConfig::XXHASH)

# The module holds a private copy of sokudo_archive, so that is built position-independent.
set_target_properties(sokudo_archive PROPERTIES POSITION_INDEPENDENT_CODE ON)

# OpenVDB in a module loaded on first use. Its copy of sokudo_archive stays local to it
# (--exclude-libs), so nothing of it interposes on the program's own. OpenVDB's own template
# statics keep default visibility: hidden, the module's copies and libopenvdb's part ways and
# openvdb::initialize() crashes.
add_library(sokudo_vdb MODULE
  io/vdb_file_check.cpp
  io/vdb_reader.cpp
  io/vdb_writer.cpp
  io/vdb_module_entry.cpp
)
# vdb_file_check.cpp decompresses internal-node values as libopenvdb will (zlib, blosc).
find_path(SOKUDO_BLOSC_INCLUDE_DIR blosc.h REQUIRED)
find_library(SOKUDO_BLOSC_LIBRARY blosc REQUIRED)
target_include_directories(sokudo_vdb PRIVATE ${SOKUDO_BLOSC_INCLUDE_DIR})
target_link_options(sokudo_vdb PRIVATE -Wl,--exclude-libs,ALL)
target_link_libraries(sokudo_vdb PRIVATE sokudo_archive nlohmann_json::nlohmann_json sokudo_warnings
                                         OpenVDB::openvdb ZLIB::ZLIB ${SOKUDO_BLOSC_LIBRARY})

add_library(sokudo_io STATIC
  io/gz_stream.cpp
  io/polygon_triangulator.cpp
  io/mesh_reader_registry.cpp
  io/obj_reader.cpp
  io/ply_reader.cpp
  io/stl_reader.cpp
  io/volume_writers.cpp
  io/volume_reader_registry.cpp
  io/volume_geometry.cpp
  io/raw_reader.cpp
  io/hdf5_reader.cpp
  io/hdf5_chunks.cpp
  io/hdf5_filters.cpp
  io/hdf5_util.cpp
  io/hdf5_geometry.cpp
  io/nifti_reader.cpp
  io/tiff_reader.cpp
  io/tiff_geometry.cpp
  io/nifti_writer.cpp
  io/crc32c.cpp
  io/zarr_array.cpp
  io/zarr_shard.cpp
  io/ome_ngff.cpp
  io/zarr_codecs.cpp
  io/zarr_chunk_source.cpp
  io/zarr_reader.cpp
  io/vdb_module.cpp
)
add_dependencies(sokudo_io sokudo_vdb)  # whatever links sokudo_io can read .vdb files
target_compile_definitions(sokudo_io PRIVATE SOKUDO_VDB_MODULE_BUILT="$<TARGET_FILE:sokudo_vdb>")
target_link_libraries(sokudo_io
  PUBLIC sokudo_archive nlohmann_json::nlohmann_json ${CMAKE_DL_LIBS}
  PRIVATE sokudo_warnings hdf5::hdf5 sokudo_nifti TIFF::TIFF ZLIB::ZLIB PkgConfig::LIBDEFLATE TBB::tbb
          zstd::libzstd_shared PkgConfig::LZ4 ${SOKUDO_BLOSC_LIBRARY})
target_include_directories(sokudo_io PRIVATE ${SOKUDO_BLOSC_INCLUDE_DIR})

# Layering: formats/ must never reach Vulkan or GLFW.
foreach(tgt sokudo_archive sokudo_io sokudo_vdb)
  get_target_property(deps ${tgt} LINK_LIBRARIES)
  foreach(d IN LISTS deps)
    if(d MATCHES "Vulkan|glfw|glslang")
      message(FATAL_ERROR "${tgt} links ${d}: formats/ must not depend on Vulkan or GLFW")
    endif()
  endforeach()
endforeach()
