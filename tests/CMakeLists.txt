# Tests mirror the tree: tests/formats, tests/tools, tests/player. GoogleTest suites run by ctest.
# Environment every test sees:
#   SOKUDO_BIN          the built `sokudo` CLI (tool tests run the binary)
#   SOKUDO_TEST_DATA    tests/data: real third-party files with provenance (a missing file fails)
#   SOKUDO_PYTHON       Debian's python3 with h5py, nibabel and numpy (independent references)
#   SOKUDO_TEST_SCRIPTS tests/scripts (Python helpers that write inputs and compute references)
find_package(GTest CONFIG REQUIRED)
include(GoogleTest)

set(SOKUDO_TEST_DATA "${CMAKE_CURRENT_SOURCE_DIR}/data")
set(SOKUDO_TEST_ENV
  "SOKUDO_BIN=$<TARGET_FILE:sokudo>"
  "SOKUDO_TEST_DATA=${SOKUDO_TEST_DATA}"
  "SOKUDO_PYTHON=${SOKUDO_PYTHON}"
  "SOKUDO_TEST_SCRIPTS=${CMAKE_CURRENT_SOURCE_DIR}/scripts")
# Under SOKUDO_SANITIZE every finding fails the test: ASan and UBSan halt at the first report
# (UBSan through -fno-sanitize-recover), LeakSanitizer runs at exit; these are the runtimes'
# defaults, so tests (and the CLI they run) need no options. scripts/test exports
# SOKUDO_SANITIZER_ENV for stack traces; the fuzz replays get it here. The write-fault tests add
# verify_asan_link_order=0 themselves to LD_PRELOAD their shim in front of the ASan runtime.
set(SOKUDO_SANITIZER_ENV
  "ASAN_OPTIONS=exitcode=86:halt_on_error=1:detect_leaks=1:strict_init_order=1"
  "UBSAN_OPTIONS=exitcode=86:halt_on_error=1:print_stacktrace=1")


add_library(sokudo_test_support STATIC support/test_support.cpp support/archive_compare.cpp)
target_include_directories(sokudo_test_support PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(sokudo_test_support PUBLIC sokudo_io GTest::gtest PRIVATE sokudo_warnings)
# The same paths as defaults, so a test binary also runs on its own outside ctest.
target_compile_definitions(sokudo_test_support PRIVATE
  SOKUDO_DEFAULT_BIN="$<TARGET_FILE:sokudo>"
  SOKUDO_DEFAULT_TEST_DATA="${SOKUDO_TEST_DATA}"
  SOKUDO_DEFAULT_PYTHON="${SOKUDO_PYTHON}"
  SOKUDO_DEFAULT_TEST_SCRIPTS="${CMAKE_CURRENT_SOURCE_DIR}/scripts")

# sokudo_add_test(NAME SOURCES ... LIBS ... [LABELS ...])
function(sokudo_add_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE sokudo_test_support GTest::gtest_main sokudo_warnings ${T_LIBS})
  add_dependencies(${name} sokudo)
  gtest_discover_tests(${name} PROPERTIES ENVIRONMENT "${SOKUDO_TEST_ENV}" LABELS "${T_LABELS}"
                       DISCOVERY_TIMEOUT 60)
endfunction()

sokudo_add_test(test_formats_archive SOURCES formats/test_archive.cpp LIBS sokudo_tools)
sokudo_add_test(test_formats_file_name SOURCES formats/test_file_name.cpp)
sokudo_add_test(test_formats_hdf5_reader SOURCES formats/test_hdf5_reader.cpp)
sokudo_add_test(test_formats_hdf5_chunks SOURCES formats/test_hdf5_chunks.cpp)
sokudo_add_test(test_formats_tiff_reader SOURCES formats/test_tiff_reader.cpp)
sokudo_add_test(test_formats_raw_holes SOURCES formats/test_raw_holes.cpp)
sokudo_add_test(test_formats_geometry SOURCES formats/test_geometry.cpp LIBS nlohmann_json::nlohmann_json)
sokudo_add_test(test_tools_volume SOURCES tools/test_volume_convert.cpp LIBS sokudo_tools)
sokudo_add_test(test_tools_value_mapper SOURCES tools/test_value_mapper.cpp LIBS sokudo_tools)
sokudo_add_test(test_tools_brick_classifier SOURCES tools/test_brick_classifier.cpp LIBS sokudo_tools)
sokudo_add_test(test_tools_vertex_welder SOURCES tools/test_vertex_welder.cpp LIBS sokudo_tools)
sokudo_add_test(test_tools_volume_semantics SOURCES tools/test_volume_semantics.cpp LIBS sokudo_tools)
sokudo_add_test(test_tools_volume_publish SOURCES tools/test_volume_publish.cpp LIBS sokudo_tools)
sokudo_add_test(test_tools_volume_numerics SOURCES tools/test_volume_numerics.cpp LIBS sokudo_tools)
sokudo_add_test(test_tools_huge_volumes SOURCES tools/test_huge_volumes.cpp LIBS sokudo_tools)
sokudo_add_test(test_tools_tiled_slabs SOURCES tools/test_tiled_slabs.cpp)
sokudo_add_test(test_tools_paged_directory SOURCES tools/test_paged_directory.cpp support/archive_surgery.cpp)
sokudo_add_test(test_tools_mesh_numerics SOURCES tools/test_mesh_numerics.cpp LIBS sokudo_tools)
sokudo_add_test(test_tools_lod_schedule SOURCES tools/test_lod_schedule.cpp LIBS sokudo_tools)
sokudo_add_test(test_tools_batch SOURCES tools/test_batch_convert.cpp LIBS sokudo_tools)
sokudo_add_test(test_tools_mpi SOURCES tools/test_mpi_convert.cpp LIBS sokudo_tools)
# Split-conversion tests run the binary under mpirun; they skip without MPI or mpirun.
find_program(SOKUDO_MPIRUN_EXE mpirun)
if(SOKUDO_HAVE_MPI AND SOKUDO_MPIRUN_EXE)
  target_compile_definitions(test_tools_mpi PRIVATE SOKUDO_MPIRUN="${SOKUDO_MPIRUN_EXE}")
else()
  target_compile_definitions(test_tools_mpi PRIVATE SOKUDO_MPIRUN="")
endif()
target_compile_definitions(test_tools_mpi PRIVATE SOKUDO_BIN_PATH="$<TARGET_FILE:sokudo>")
sokudo_add_test(test_formats_nifti_io SOURCES formats/test_nifti_io.cpp LIBS nlohmann_json::nlohmann_json)
sokudo_add_test(test_formats_vdb_io SOURCES formats/test_vdb_io.cpp LIBS OpenVDB::openvdb)
sokudo_add_test(test_formats_mesh_readers SOURCES formats/test_mesh_readers.cpp LIBS sokudo_tools ZLIB::ZLIB)
sokudo_add_test(test_tools_mesh SOURCES tools/test_mesh_convert.cpp LIBS sokudo_tools)
sokudo_add_test(test_tools_mesh_out_of_core SOURCES tools/test_mesh_out_of_core.cpp LIBS sokudo_tools)

# Hardening: bad inputs, damaged archives, write faults (see tests/README.md for the table).
add_library(sokudo_fault_inject SHARED support/fault_inject.c)
target_link_libraries(sokudo_fault_inject PRIVATE ${CMAKE_DL_LIBS})
sokudo_add_test(test_tools_write_faults SOURCES tools/test_write_faults.cpp)
target_compile_definitions(test_tools_write_faults PRIVATE SOKUDO_FAULT_SHIM="$<TARGET_FILE:sokudo_fault_inject>")
add_dependencies(test_tools_write_faults sokudo_fault_inject)
sokudo_add_test(test_formats_damaged_archive SOURCES formats/test_damaged_archive.cpp support/archive_surgery.cpp
                LIBS sokudo_tools zstd::libzstd_shared)
sokudo_add_test(test_tools_shared_payloads SOURCES tools/test_shared_payloads.cpp support/archive_surgery.cpp
                LIBS nlohmann_json::nlohmann_json)
sokudo_add_test(test_tools_bad_inputs SOURCES tools/test_bad_inputs.cpp LIBS sokudo_tools)
sokudo_add_test(test_formats_zarr SOURCES formats/test_zarr_format.cpp LIBS sokudo_io)
sokudo_add_test(test_tools_zarr_export SOURCES tools/test_zarr_export.cpp support/archive_surgery.cpp LIBS sokudo_tools)
sokudo_add_test(test_tools_zarr_import SOURCES tools/test_zarr_import.cpp LIBS nlohmann_json::nlohmann_json)
sokudo_add_test(test_tools_zarr_serve SOURCES tools/test_zarr_serve.cpp)

# Layering in every direction (also checked by the build: target sokudo_layering).
add_test(NAME layering_every_direction
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/scripts/check_layering.sh ${PROJECT_SOURCE_DIR})
# Every source as clang-format formats it (.clang-format, docs/style.md).
add_test(NAME formatting COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/scripts/check_format.sh ${PROJECT_SOURCE_DIR})
# No function over 120 lines in formats/, tools/, player/; prints the ten longest (docs/style.md).
add_test(NAME function_lengths
         COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/scripts/function_lengths.py ${PROJECT_SOURCE_DIR})
# docs/targets.md: every generated block has its producer in scripts/bench-targets and holds a
# complete run; the same check on a copy without one block must fail.
add_test(NAME bench_targets_blocks COMMAND ${PROJECT_SOURCE_DIR}/scripts/bench-targets --check)
add_test(NAME bench_targets_blocks_missing_block_is_found
         COMMAND sh -c "f=$(mktemp) && sed '/<!-- bench: mpi -->/,/<!-- .bench: mpi -->/d' \"$1\" > \"$f\" && \"$2\" --check --file \"$f\"; r=$?; rm -f \"$f\"; exit $r"
                 sh ${PROJECT_SOURCE_DIR}/docs/targets.md ${PROJECT_SOURCE_DIR}/scripts/bench-targets)
set_tests_properties(bench_targets_blocks_missing_block_is_found PROPERTIES PASS_REGULAR_EXPRESSION
                     "producer 'mpi' has no block")
add_subdirectory(bench)

# Player tests: only where the player was configured (Vulkan, GLFW, glslang found).
# CMake 3.25's gtest_discover_tests passes only the first entry of a list-valued ENVIRONMENT, so
# the player tests also receive their environment as a compile definition (player_test_env.h).
if(TARGET sokudo-play)
  # XDG_CACHE_HOME: the player's pipeline cache and Mesa's shader cache stay in the build tree.
  set(player_env ${SOKUDO_TEST_ENV} "SOKUDO_PLAY=$<TARGET_FILE:sokudo-play>" "XDG_RUNTIME_DIR=/tmp"
      "XDG_CACHE_HOME=${CMAKE_BINARY_DIR}/test-cache")
  # Sanitizer builds: lavapipe's own leaks are suppressed by player/lsan.supp, which needs the
  # driver preloaded so its frames keep their names (see that file).
  if(SOKUDO_SANITIZE)
    find_file(SOKUDO_LAVAPIPE_ICD libvulkan_lvp.so PATHS /usr/lib/x86_64-linux-gnu /usr/lib64 /usr/lib NO_DEFAULT_PATH)
    if(SOKUDO_LAVAPIPE_ICD)
      list(APPEND player_env "SOKUDO_PLAYER_PRELOAD=${SOKUDO_LAVAPIPE_ICD}"
           "LSAN_OPTIONS=suppressions=${CMAKE_CURRENT_SOURCE_DIR}/player/lsan.supp")
    endif()
  endif()
  # Mesa 25.0's lavapipe (sparse residency, mesh shaders), unpacked by scripts/setup-mesa25.
  list(APPEND player_env "SOKUDO_MESA25_PREFIX=${PROJECT_SOURCE_DIR}/.mesa25")
  list(JOIN player_env "|" player_env_joined)
  sokudo_add_test(test_player_bookkeeping SOURCES player/test_sparse_page_map.cpp player/test_brick_cache.cpp
                  player/test_budget_plan.cpp
                  LIBS sokudo_player_core)
  sokudo_add_test(test_player_mesh_visibility SOURCES player/test_mesh_visibility.cpp LIBS sokudo_player)
  # In-process checks of the player's algorithms on archives the library converts (no CLI, no device).
  sokudo_add_test(test_player_algorithms SOURCES player/test_apron_assembly.cpp player/test_skip_rules.cpp
                  player/test_brick_cells.cpp player/test_pixel_rect.cpp
                  LIBS sokudo_player sokudo_tools)
  # sokudo_player_test(NAME SOURCES ... [LIBS ...]): a suite that runs sokudo-play, registered
  # twice: on the system's Vulkan driver, and as mesa25.* on Mesa 25 lavapipe (player_test_env.h).
  function(sokudo_player_test name)
    cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
    sokudo_add_test(${name} SOURCES ${T_SOURCES} LIBS ${T_LIBS} LABELS player)
    add_dependencies(${name} sokudo-play)
    target_compile_definitions(${name} PRIVATE "SOKUDO_PLAYER_TEST_ENV=\"${player_env_joined}\"")
    gtest_discover_tests(${name} TEST_PREFIX mesa25. PROPERTIES ENVIRONMENT "SOKUDO_VK_DRIVER=mesa25"
                         LABELS "player;mesa25" DISCOVERY_TIMEOUT 60)
  endfunction()
  sokudo_player_test(test_player_render SOURCES player/test_player_render.cpp)
  sokudo_player_test(test_player_world SOURCES player/test_player_world.cpp)
  sokudo_player_test(test_player_window SOURCES player/test_player_window.cpp)
  sokudo_player_test(test_player_mesh SOURCES player/test_player_mesh.cpp support/archive_surgery.cpp)
  sokudo_player_test(test_player_faults SOURCES player/test_player_faults.cpp support/archive_surgery.cpp)
  sokudo_player_test(test_pipeline_cache SOURCES player/test_pipeline_cache.cpp LIBS sokudo_player)
  # Numerical stress tests of the ray marcher; they build their sparse archives with the engine.
  sokudo_player_test(test_player_numerics SOURCES player/test_player_numerics.cpp LIBS sokudo_tools)
  # The hardware paths against the portable ones, on Mesa 25 lavapipe whatever the suite's driver.
  sokudo_add_test(test_player_hardware SOURCES player/test_player_hardware.cpp LIBS sokudo_tools LABELS "player;mesa25")
  add_dependencies(test_player_hardware sokudo-play)
  target_compile_definitions(test_player_hardware PRIVATE "SOKUDO_PLAYER_TEST_ENV=\"${player_env_joined}\"")
endif()

# Every pipeline in pipelines/ runs end to end on its small generated input (scripts/run-pipeline);
# exit 77 (a stage this build does not have yet) reports as skipped.
file(GLOB SOKUDO_PIPELINE_FILES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/pipelines/*.toml)
set(SOKUDO_PIPELINE_PLAY "")
if(TARGET sokudo-play)
  set(SOKUDO_PIPELINE_PLAY --play $<TARGET_FILE:sokudo-play>)
endif()
foreach(pipeline_file IN LISTS SOKUDO_PIPELINE_FILES)
  get_filename_component(pipeline_name ${pipeline_file} NAME_WE)
  add_test(NAME pipeline_${pipeline_name}
           COMMAND ${SOKUDO_PYTHON} ${PROJECT_SOURCE_DIR}/scripts/run-pipeline ${pipeline_file} --generate
                   --workdir ${CMAKE_CURRENT_BINARY_DIR}/pipelines/${pipeline_name}
                   --sokudo $<TARGET_FILE:sokudo> ${SOKUDO_PIPELINE_PLAY})
  set(pipeline_env "XDG_RUNTIME_DIR=/tmp")
  if(SOKUDO_SANITIZE)
    # End to end under ASan + UBSan, without leak detection: the pipelines run their conversions
    # under mpirun (Open MPI's own leaks have no names to suppress, see test_mpi_convert.cpp) and
    # render on lavapipe. Each stage is leak-checked by its own tests.
    list(APPEND pipeline_env "ASAN_OPTIONS=exitcode=86:halt_on_error=1:detect_leaks=0:strict_init_order=1")
  endif()
  set_tests_properties(pipeline_${pipeline_name} PROPERTIES SKIP_RETURN_CODE 77 LABELS pipeline
                       ENVIRONMENT "${pipeline_env}")
endforeach()
add_subdirectory(fuzz)
