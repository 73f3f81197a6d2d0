# Benchmark peers and floors (not tests: they time things). Run by scripts/bench-*.
add_executable(bench_read_floor bench_read_floor.cpp)
target_link_libraries(bench_read_floor PRIVATE sokudo_formats sokudo_warnings)

add_executable(bench_vdb_dense bench_vdb_dense.cpp)
target_link_libraries(bench_vdb_dense PRIVATE OpenVDB::openvdb)
