# Benchmark peers and floors (not tests: they time things). Run by scripts/bench-*.
add_executable(bench_read_floor bench_read_floor.cpp)
target_link_libraries(bench_read_floor PRIVATE sokudo_io sokudo_warnings)

# libhdf5's own H5Dread of a whole dataset (the HDF5 floor in scripts/bench-convert).
add_executable(bench_h5dread bench_h5dread.cpp)
target_link_libraries(bench_h5dread PRIVATE hdf5::hdf5)

add_executable(bench_vdb_dense bench_vdb_dense.cpp)
target_link_libraries(bench_vdb_dense PRIVATE OpenVDB::openvdb)
target_include_directories(bench_vdb_dense PRIVATE ${PROJECT_SOURCE_DIR})

# sokudo's meshlet builder against meshopt_buildMeshlets (scripts/bench-meshlets).
add_executable(bench_meshlets bench_meshlets.cpp)
target_link_libraries(bench_meshlets PRIVATE sokudo_tools meshoptimizer::meshoptimizer sokudo_warnings)

# The machine's own thread scaling (register work, memory streaming, page zeroing): the ceiling of
# any speedup here (scripts/bench-convert prints it beside the --threads ratio).
find_package(Threads REQUIRED)
add_executable(bench_core_scaling bench_core_scaling.cpp)
target_link_libraries(bench_core_scaling PRIVATE Threads::Threads sokudo_warnings)
