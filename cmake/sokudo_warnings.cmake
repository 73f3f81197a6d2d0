# Warnings and sanitizers as INTERFACE targets, linked PRIVATE by every sokudo target.
add_library(sokudo_warnings INTERFACE)
target_compile_options(sokudo_warnings INTERFACE -Wall -Wextra -Wshadow -Wno-missing-field-initializers)
if(SOKUDO_WERROR)
  target_compile_options(sokudo_warnings INTERFACE -Werror)
endif()

# SOKUDO_SANITIZE: ASan + UBSan on every target of the tree (libraries, tools, tests, player,
# fuzz replay drivers, benchmarks). Set directory-wide rather than through an INTERFACE target so
# a target that forgets to link one is still instrumented. UBSan findings abort (no recovery) so
# a test cannot pass with undefined behaviour in it. Test-time options: tests/CMakeLists.txt.
#
# SOKUDO_FUZZ (clang only): every target gets coverage instrumentation (fuzzer-no-link) with
# ASan + UBSan; the fuzz targets in tests/fuzz link libFuzzer's main (-fsanitize=fuzzer).
add_library(sokudo_sanitize INTERFACE)
if(SOKUDO_SANITIZE OR SOKUDO_FUZZ)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
  # Every finding exits 86 (cmake/sanitizer_options.c): linked into every target made after this.
  add_library(sokudo_sanitizer_options INTERFACE)
  target_sources(sokudo_sanitizer_options INTERFACE ${CMAKE_CURRENT_LIST_DIR}/sanitizer_options.c)
  link_libraries(sokudo_sanitizer_options)
endif()
if(SOKUDO_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "SOKUDO_FUZZ needs clang (configure with CC=clang CXX=clang++; scripts/fuzz does)")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()
