# Every third-party package, found once. Package names are Debian 12's (scripts/setup installs them).
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
find_package(ZLIB REQUIRED)
find_package(zstd CONFIG REQUIRED)
find_package(TBB CONFIG REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(TIFF REQUIRED)
find_package(PNG REQUIRED)
find_package(meshoptimizer CONFIG REQUIRED)
pkg_check_modules(XXHASH REQUIRED IMPORTED_TARGET libxxhash)
# HDF5 deflate chunks are inflated by libdeflate on the worker pool (formats/io/hdf5_chunks.h):
# several times faster than zlib, which libhdf5 runs on one thread.
pkg_check_modules(LIBDEFLATE REQUIRED IMPORTED_TARGET libdeflate)
pkg_check_modules(LZ4 REQUIRED IMPORTED_TARGET liblz4)          # PkgConfig::LZ4 (Zarr lz4 chunks)
pkg_check_modules(MHD REQUIRED IMPORTED_TARGET libmicrohttpd)   # PkgConfig::MHD (sokudo serve)

# NIfTI's CMake config in Debian points at a wrong library path; find the pieces directly.
find_path(NIFTI_INCLUDE_DIR nifti2_io.h PATH_SUFFIXES nifti REQUIRED)
find_library(NIFTI2_LIBRARY nifti2 REQUIRED)
find_library(NIFTIIO_LIBRARY niftiio REQUIRED)
find_library(ZNZ_LIBRARY znz REQUIRED)
add_library(sokudo_nifti INTERFACE)
target_include_directories(sokudo_nifti SYSTEM INTERFACE ${NIFTI_INCLUDE_DIR})
# Only nifti2: libniftiio exports the same symbol names with NIfTI-1 (32-bit) layouts.
target_link_libraries(sokudo_nifti INTERFACE ${NIFTI2_LIBRARY} ${ZNZ_LIBRARY} ZLIB::ZLIB m)

list(APPEND CMAKE_MODULE_PATH /usr/lib/x86_64-linux-gnu/cmake/OpenVDB)
find_package(OpenVDB REQUIRED)

if(SOKUDO_WITH_MPI)
  find_package(MPI COMPONENTS C)
endif()

# Tests write inputs the way real tools do (h5py, nibabel). Debian's interpreter has them.
find_program(SOKUDO_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT SOKUDO_PYTHON)
  find_program(SOKUDO_PYTHON python3)
endif()
find_package(nlohmann_json CONFIG REQUIRED)          # nlohmann_json::nlohmann_json (info --json, stats)
