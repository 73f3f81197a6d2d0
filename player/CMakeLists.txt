# player/: sokudo-play, the Vulkan streaming ray marcher. Table of contents (data path order):
#   vk_check.h            VK_CHECK: always-on, names call/file/line
#   vk_device.*           instance, physical device choice (with reasons), device, queue
#   vk_resources.*        buffers, images, memory (all tracked for the budget), command helpers
#   vk_shaders.*          shader modules and per-mode specialised compute pipelines
#   vk_pipeline_cache.*   the VkPipelineCache kept on disk between launches, creation timed
#   vk_swapchain.*        swapchain (SUBOPTIMAL / OUT_OF_DATE handled by the caller)
#   work_queue.h          worker threads turning wanted keys into items; the frame loop never waits
#   brick_streamer.*      on a work queue: decode bricks from the mapped archive, build apron slots
#   brick_visibility.*    per-brick dilated ranges, skip flags, frustum / LOD selection
#   brick_cells.*         per-brick 8^3 cell ranges (with the filter's voxel around) for finer leaps
#   brick_cache.*         slot <-> brick bookkeeping with LRU eviction
#   residency.h           the residency interface
#   residency_atlas.*     portable: page table + 3D atlas with apron
#   residency_sparse.*    hardware: sparse 3D image per level, batched binds (sparse_page_map.*)
#   budget_plan.*         the GPU budget split (pure: unit tested without a device)
#   renderer_registry.*   renderers with requirements, priority, budget demand and layer factory; --list-renderers
#   volume_renderer.*     ray-march dispatch, page table / feedback / LUT / output image
#   mesh_streamer.*       on a work queue: decode meshlet pages from the mapped archive
#   mesh_visibility.*     scene space, camera matrices matching the rays, frustum/cone tests, page choice
#   mesh_renderer.*       meshlet paths: compute cull -> indirect draws -> vertex pulling, or task + mesh shaders
#   layer.h               the layer interface: stream / record / record_eye / finish / picture / stats
#   volume_layer.*        a volume: brick streaming + residency + ray march, over the picture below
#   mesh_layer.*          a mesh: page streaming + page pool + meshlet draw
#   camera.*, transfer_function.*, png_writer.*
#   play_settings.h       PlayerSettings (what the command line asked for)
#   player_session.*      one archive: objects -> layers (by the registry), scene, budget split, frame loop
#   presenter_headless.*  --headless: frames, complete-frame wait, PNG + stats
#   presenter_window.*    GLFW window, mouse camera, keys
#   play_cli.cpp          the command line (CLI11 only here), play_main.cpp the entry point
find_package(Threads REQUIRED)
add_library(sokudo_player_core STATIC
  sparse_page_map.cpp
  budget_plan.cpp
  brick_cache.cpp
)
target_include_directories(sokudo_player_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(sokudo_player_core PUBLIC Vulkan::Vulkan PRIVATE sokudo_warnings)

add_library(sokudo_player STATIC
  vk_device.cpp
  vk_resources.cpp
  vk_shaders.cpp
  vk_pipeline_cache.cpp
  vk_swapchain.cpp
  brick_cells.cpp
  brick_streamer.cpp
  brick_visibility.cpp
  time_sharing.cpp
  residency_atlas.cpp
  residency_sparse.cpp
  renderer_registry.cpp
  volume_renderer.cpp
  mesh_streamer.cpp
  mesh_visibility.cpp
  mesh_renderer.cpp
  volume_layer.cpp
  mesh_layer.cpp
  camera.cpp
  transfer_function.cpp
  png_writer.cpp
  player_session.cpp
  presenter_headless.cpp
)
target_include_directories(sokudo_player PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(sokudo_player
  PUBLIC sokudo_archive sokudo_player_core Vulkan::Vulkan glm::glm Threads::Threads
  PRIVATE sokudo_shader_blobs PNG::PNG nlohmann_json::nlohmann_json sokudo_warnings)

add_executable(sokudo-play play_main.cpp play_cli.cpp presenter_window.cpp)
target_link_libraries(sokudo-play PRIVATE sokudo_player glfw CLI11::CLI11 sokudo_warnings)
