cmake_minimum_required(VERSION 3.20)
project(sokudo VERSION 0.1.0 LANGUAGES C CXX)

# Layers (enforced below): formats/ <- tools/ ; formats/ <- player/.
# formats/ and tools/ never see Vulkan or GLFW, so a cluster node without a GPU stack builds them.
option(SOKUDO_BUILD_PLAYER "Build sokudo-play (needs Vulkan, glslang, GLFW)" ON)
option(SOKUDO_BUILD_TESTS "Build the GoogleTest suites" ON)
option(SOKUDO_WITH_MPI "Build the MPI conversion path when OpenMPI is found" ON)
option(SOKUDO_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(SOKUDO_FUZZ "Build libFuzzer targets (needs clang)" OFF)
option(SOKUDO_WERROR "Treat warnings as errors" OFF)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "" FORCE)
endif()

include(cmake/sokudo_warnings.cmake)
include(cmake/sokudo_dependencies.cmake)

# The layering rule (tests/scripts/check_layering.sh) is checked by every build: a wrong include
# fails it before anything compiles, and again whenever a source under formats/, tools/ or
# player/ changes.
file(GLOB_RECURSE SOKUDO_LAYERED_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/formats/*.[ch]*
     ${PROJECT_SOURCE_DIR}/tools/*.[ch]* ${PROJECT_SOURCE_DIR}/player/*.[ch]*)
add_custom_command(OUTPUT ${CMAKE_BINARY_DIR}/layering.ok
                   COMMAND sh ${PROJECT_SOURCE_DIR}/tests/scripts/check_layering.sh ${PROJECT_SOURCE_DIR}
                   COMMAND ${CMAKE_COMMAND} -E touch ${CMAKE_BINARY_DIR}/layering.ok
                   DEPENDS ${SOKUDO_LAYERED_SOURCES} ${PROJECT_SOURCE_DIR}/tests/scripts/check_layering.sh
                   COMMENT "Checking the layering of formats/, tools/ and player/" VERBATIM)
add_custom_target(sokudo_layering ALL DEPENDS ${CMAKE_BINARY_DIR}/layering.ok)

add_subdirectory(formats)
add_subdirectory(tools)
# The player is optional at configure time: without Vulkan (and glslangValidator), GLFW or libpng
# it is skipped with a message and formats/ and tools/ still build.
if(SOKUDO_BUILD_PLAYER)
  find_package(Vulkan COMPONENTS glslangValidator)
  find_package(glfw3 CONFIG QUIET)
  find_package(glm CONFIG QUIET)
  if(Vulkan_FOUND AND TARGET Vulkan::glslangValidator AND TARGET glfw AND TARGET glm::glm AND TARGET PNG::PNG)
    add_subdirectory(shaders)
    add_subdirectory(player)
  else()
    message(STATUS "sokudo-play skipped: needs Vulkan + glslangValidator, GLFW 3, GLM and libpng "
                   "(found Vulkan=${Vulkan_FOUND} glfw3=${glfw3_FOUND} glm=${glm_FOUND} PNG=${PNG_FOUND})")
  endif()
endif()
if(SOKUDO_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
elseif(SOKUDO_FUZZ)
  add_subdirectory(tests/fuzz)  # scripts/fuzz builds only the fuzz targets
endif()
