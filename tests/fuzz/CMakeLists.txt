# Fuzz targets, one per decoder of untrusted bytes. Each defines LLVMFuzzerTestOneInput and has a
# seed corpus in tests/fuzz/<name>/ (made by tests/fuzz/make_seeds.sh; crash reproducers are
# added there too). With SOKUDO_FUZZ (clang) they link libFuzzer: scripts/fuzz runs them. In
# every other build they link fuzz_replay_main.cpp and ctest replays each corpus as a test
# (label "fuzz"), under ASan+UBSan when SOKUDO_SANITIZE is on.
add_library(sokudo_fuzz_support STATIC fuzz_support.cpp)
target_include_directories(sokudo_fuzz_support PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(sokudo_fuzz_support PRIVATE sokudo_warnings)

# sokudo_add_fuzzer(NAME SOURCES ... [LIBS ...] [DEFINES ...] [ASAN_OPTIONS a=1:b=2]); corpus in
# tests/fuzz/NAME/. ASAN_OPTIONS are appended to the replay's sanitizer options; scripts/fuzz
# applies the same per-target options (keep the two in step).
function(sokudo_add_fuzzer name)
  cmake_parse_arguments(F "" "ASAN_OPTIONS" "SOURCES;LIBS;DEFINES" ${ARGN})
  add_executable(fuzz_${name} ${F_SOURCES})
  target_link_libraries(fuzz_${name} PRIVATE sokudo_fuzz_support sokudo_io sokudo_warnings ${F_LIBS})
  target_compile_definitions(fuzz_${name} PRIVATE ${F_DEFINES})
  if(SOKUDO_FUZZ)
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  else()
    target_sources(fuzz_${name} PRIVATE fuzz_replay_main.cpp)
    add_test(NAME fuzz_${name}_replays_corpus COMMAND fuzz_${name} ${CMAKE_CURRENT_SOURCE_DIR}/${name})
    set(env ${SOKUDO_SANITIZER_ENV})
    # libFuzzer's -malloc_limit_mb: one allocation over 2 GiB is a finding (or, with
    # allocator_may_return_null=1, a null the code under test must handle).
    list(TRANSFORM env REPLACE "^ASAN_OPTIONS=(.*)$" "ASAN_OPTIONS=\\1:max_allocation_size_mb=2048")
    if(F_ASAN_OPTIONS)
      list(TRANSFORM env REPLACE "^ASAN_OPTIONS=(.*)$" "ASAN_OPTIONS=\\1:${F_ASAN_OPTIONS}")
    endif()
    set_tests_properties(fuzz_${name}_replays_corpus PROPERTIES LABELS fuzz ENVIRONMENT "${SOKUDO_TEST_ENV};${env};LSAN_OPTIONS=suppressions=${CMAKE_CURRENT_SOURCE_DIR}/lsan.supp")
  endif()
  set_property(GLOBAL APPEND PROPERTY SOKUDO_FUZZ_TARGETS ${name})
endfunction()

sokudo_add_fuzzer(archive SOURCES fuzz_archive.cpp)
sokudo_add_fuzzer(mesh_tables SOURCES fuzz_archive.cpp)
sokudo_add_fuzzer(brick_decode SOURCES fuzz_brick_decode.cpp)
sokudo_add_fuzzer(raw SOURCES fuzz_raw.cpp)
sokudo_add_fuzzer(nifti SOURCES fuzz_volume_reader.cpp DEFINES SOKUDO_FUZZ_FORMAT="nifti" SOKUDO_FUZZ_SUFFIX=".nii")
sokudo_add_fuzzer(tiff SOURCES fuzz_volume_reader.cpp DEFINES SOKUDO_FUZZ_FORMAT="tiff" SOKUDO_FUZZ_SUFFIX=".tif")
sokudo_add_fuzzer(tiff_stack SOURCES fuzz_volume_reader.cpp
                  DEFINES SOKUDO_FUZZ_FORMAT="tiff" SOKUDO_FUZZ_SUFFIX=".tif" SOKUDO_FUZZ_STACK)
# libhdf5 sizes some allocations by the file; a request it cannot get (2^48 bytes from a mutated
# header, hdf5/oom-h5c-protect-huge-malloc.h5) is NULL and an error in a release build, and the
# same under ASan with allocator_may_return_null=1 instead of an abort. Allocations that do
# succeed are still bounded by the fuzzer's -malloc_limit_mb / -rss_limit_mb.
sokudo_add_fuzzer(hdf5 SOURCES fuzz_volume_reader.cpp DEFINES SOKUDO_FUZZ_FORMAT="hdf5" SOKUDO_FUZZ_SUFFIX=".h5"
                  ASAN_OPTIONS allocator_may_return_null=1)
sokudo_add_fuzzer(vdb SOURCES fuzz_volume_reader.cpp DEFINES SOKUDO_FUZZ_FORMAT="vdb" SOKUDO_FUZZ_SUFFIX=".vdb")
sokudo_add_fuzzer(obj SOURCES fuzz_mesh_reader.cpp DEFINES SOKUDO_FUZZ_MESH_READER=read_obj SOKUDO_FUZZ_SUFFIX=".obj")
sokudo_add_fuzzer(ply SOURCES fuzz_mesh_reader.cpp DEFINES SOKUDO_FUZZ_MESH_READER=read_ply SOKUDO_FUZZ_SUFFIX=".ply")
sokudo_add_fuzzer(stl SOURCES fuzz_mesh_reader.cpp DEFINES SOKUDO_FUZZ_MESH_READER=read_stl SOKUDO_FUZZ_SUFFIX=".stl")
sokudo_add_fuzzer(zarr SOURCES fuzz_zarr.cpp LIBS nlohmann_json::nlohmann_json)

# The list scripts/fuzz runs.
get_property(SOKUDO_FUZZ_TARGETS GLOBAL PROPERTY SOKUDO_FUZZ_TARGETS)
file(GENERATE OUTPUT ${CMAKE_BINARY_DIR}/fuzz_targets.txt CONTENT "$<JOIN:${SOKUDO_FUZZ_TARGETS},\n>\n")
