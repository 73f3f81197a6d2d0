#include "player/presenter_window.h"

#define GLFW_INCLUDE_VULKAN
#include <GLFW/glfw3.h>

#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "formats/archive/exit_codes.h"
#include "player/png_writer.h"
#include "player/transfer_function.h"
#include "player/vk_check.h"
#include "player/vk_swapchain.h"
#include "shaders/config.h"

namespace sokudo {

namespace {

struct Input {
  PlayerSession* p = nullptr;
  double last_x = 0, last_y = 0;
  bool orbiting = false, panning = false, screenshot = false;
  size_t preset = 0;
};

void on_key(GLFWwindow* w, int key, int, int action, int) {
  if (action != GLFW_PRESS && action != GLFW_REPEAT) return;
  auto* in = static_cast<Input*>(glfwGetWindowUserPointer(w));
  PlayerSession& p = *in->p;
  auto [lo, hi] = p.window();
  const double span = hi - lo;
  switch (key) {
    case GLFW_KEY_ESCAPE:
    case GLFW_KEY_Q:
      glfwSetWindowShouldClose(w, 1);
      break;
    case GLFW_KEY_M:
      p.set_mode((p.mode() + 1) % 3);
      break;
    case GLFW_KEY_W:
      p.set_window(lo + 0.05 * span, hi + 0.05 * span);
      break;
    case GLFW_KEY_S:
      p.set_window(lo - 0.05 * span, hi - 0.05 * span);
      break;
    case GLFW_KEY_A:
      p.set_window(lo + 0.05 * span, hi - 0.05 * span);
      break;
    case GLFW_KEY_D:
      p.set_window(lo - 0.05 * span, hi + 0.05 * span);
      break;
    case GLFW_KEY_T:
      in->preset = (in->preset + 1) % transfer_presets().size();
      (void)p.set_transfer(transfer_presets()[in->preset]);
      break;
    case GLFW_KEY_PERIOD:
      p.set_time((p.time() + 1) % p.timesteps());
      break;
    case GLFW_KEY_COMMA:
      p.set_time((p.time() + p.timesteps() - 1) % p.timesteps());
      break;
    case GLFW_KEY_O:
      p.camera().ortho = !p.camera().ortho;
      break;
    case GLFW_KEY_K: {
      static bool skip = true;
      skip = !skip;
      p.set_skip(skip);
      break;
    }
    case GLFW_KEY_P:
      in->screenshot = true;
      break;
    default:
      break;
  }
}

void on_button(GLFWwindow* w, int button, int action, int) {
  auto* in = static_cast<Input*>(glfwGetWindowUserPointer(w));
  glfwGetCursorPos(w, &in->last_x, &in->last_y);
  if (button == GLFW_MOUSE_BUTTON_LEFT)
    in->orbiting = action == GLFW_PRESS;
  else
    in->panning = action == GLFW_PRESS;
}

void on_move(GLFWwindow* w, double x, double y) {
  auto* in = static_cast<Input*>(glfwGetWindowUserPointer(w));
  const double dx = x - in->last_x, dy = y - in->last_y;
  in->last_x = x, in->last_y = y;
  Camera& c = in->p->camera();
  if (in->orbiting) orbit(c, dx * 0.4, -dy * 0.4);
  if (in->panning) pan(c, -dx * c.radius / 300.0 / c.zoom, -dy * c.radius / 300.0 / c.zoom);
}

void on_scroll(GLFWwindow* w, double, double dy) {
  auto* in = static_cast<Input*>(glfwGetWindowUserPointer(w));
  Camera& c = in->p->camera();
  c.zoom = std::clamp(c.zoom * (dy > 0 ? 1.1 : 1 / 1.1), 0.05, 100.0);
}

// The key, button, cursor and scroll callbacks, reaching the session through `in` (which must
// outlive the frame loop: GLFW keeps only the pointer).
void attach_input(GLFWwindow* win, Input& in) {
  glfwSetWindowUserPointer(win, &in);
  glfwSetKeyCallback(win, on_key);
  glfwSetMouseButtonCallback(win, on_button);
  glfwSetCursorPosCallback(win, on_move);
  glfwSetScrollCallback(win, on_scroll);
}

// GLFW and a window with no client API (Vulkan presents to it). Null when either is missing,
// with the reason on stderr and GLFW shut down again.
GLFWwindow* open_window(const PlayerSettings& s) {
  if (!glfwInit()) {
    std::fprintf(stderr, "sokudo-play: cannot initialise GLFW (no display? use --headless)\n");
    return nullptr;
  }
  if (!glfwVulkanSupported()) {
    std::fprintf(stderr, "sokudo-play: GLFW finds no Vulkan loader / surface support\n");
    glfwTerminate();
    return nullptr;
  }
  glfwWindowHint(GLFW_CLIENT_API, GLFW_NO_API);
  GLFWwindow* win = glfwCreateWindow(int(s.width), int(s.height), "sokudo-play", nullptr, nullptr);
  if (!win) {
    std::fprintf(stderr, "sokudo-play: cannot create a window\n");
    glfwTerminate();
    return nullptr;
  }
  return win;
}

// A new swapchain at the framebuffer's current size, once the device is idle; a minimised
// (zero-sized) window is waited out first, unless it is closed meanwhile.
void recreate_swapchain(const vk::Device& d, GLFWwindow* win, VkSurfaceKHR surface, vk::Swapchain& sc) {
  int fw, fh;
  vkDeviceWaitIdle(d.device);
  glfwGetFramebufferSize(win, &fw, &fh);
  while ((fw == 0 || fh == 0) && !glfwWindowShouldClose(win)) glfwWaitEvents(), glfwGetFramebufferSize(win, &fw, &fh);
  vk::Swapchain fresh = vk::create_swapchain(d, surface, uint32_t(fw), uint32_t(fh), sc.swapchain);
  vk::destroy_swapchain(d, sc);
  sc = fresh;
}

// The commands appended to the session's frame: the picture blitted (scaled to the window) onto
// the acquired swapchain image, which is left ready to present.
void record_blit(VkCommandBuffer cmd, PlayerSession& p, VkImage target, VkImageLayout from, VkExtent2D extent) {
  vk::image_barrier(cmd, target, from, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, 0, VK_ACCESS_TRANSFER_WRITE_BIT,
                    VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT);
  VkImageBlit b{};
  b.srcSubresource = b.dstSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
  b.srcOffsets[1] = {int32_t(p.width()), int32_t(p.height()), 1};
  b.dstOffsets[1] = {int32_t(extent.width), int32_t(extent.height), 1};
  vkCmdBlitImage(cmd, p.output_image(), VK_IMAGE_LAYOUT_GENERAL, target, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, 1, &b,
                 VK_FILTER_LINEAR);
  vk::image_barrier(cmd, target, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, VK_IMAGE_LAYOUT_PRESENT_SRC_KHR,
                    VK_ACCESS_TRANSFER_WRITE_BIT, 0, VK_PIPELINE_STAGE_TRANSFER_BIT,
                    VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT);
}

// The P key's screenshot: the frame's readback as sokudo-play-NNNN.png in the working directory.
void save_screenshot(PlayerSession& p, int shot) {
  char name[64];
  std::snprintf(name, sizeof name, "sokudo-play-%04d.png", shot);
  Status st = write_png_rgba(name, p.readback(), p.width(), p.height());
  std::fprintf(stderr, "sokudo-play: %s %s\n", st ? "wrote" : "cannot write", name);
}

// The window title shows the mode, frame time and streaming state; at most every 0.25 s
// (title_at: when it last changed).
void update_title(GLFWwindow* win, PlayerSession& p, const PlayerSession::FrameResult& r, double& title_at) {
  const char* modes[3] = {"dvr", "mip", "iso"};
  const double now = glfwGetTime();
  if (now - title_at > 0.25) {
    title_at = now;
    char title[256];
    auto [lo, hi] = p.window();
    std::snprintf(title, sizeof title,
                  "sokudo-play  %s  %.1f ms  %s  streaming %zu  resident %u/%s  t %u/%u  window %.4g:%.4g  %s",
                  modes[p.mode()], r.ms, r.complete ? "complete" : "refining", p.streaming(), p.resident(),
                  p.residency_name(), p.time(), p.timesteps(), lo, hi, p.renderer_name());
    glfwSetWindowTitle(win, title);
  }
}

// Frames until the window closes (or --quit-after frames, running --screenshot-cmd before the
// last): acquire, render with the blit appended, present; an out-of-date or suboptimal swapchain
// is recreated.
void frame_loop(const PlayerSettings& s, PlayerSession& p, Input& in, GLFWwindow* win, VkSurfaceKHR surface,
                vk::Swapchain& sc, VkSemaphore acquired, VkSemaphore rendered) {
  const vk::Device& d = p.device();
  int shots = 0;
  double title_at = 0;
  uint32_t frames = 0;
  while (!glfwWindowShouldClose(win)) {
    glfwPollEvents();
    if (s.quit_after && frames + 1 == s.quit_after && !s.screenshot_cmd.empty()) {
      vkDeviceWaitIdle(d.device);
      if (std::system(s.screenshot_cmd.c_str()) != 0)
        std::fprintf(stderr, "sokudo-play: --screenshot-cmd failed: %s\n", s.screenshot_cmd.c_str());
    }
    if (s.quit_after && frames++ >= s.quit_after) break;
    uint32_t index = 0;
    VkResult ar = vk::acquire(d, sc, acquired, &index);
    if (ar == VK_ERROR_OUT_OF_DATE_KHR) {
      recreate_swapchain(d, win, surface, sc);
      continue;
    }
    if (ar != VK_SUCCESS && ar != VK_SUBOPTIMAL_KHR) vk::fail("vkAcquireNextImageKHR", ar, __FILE__, __LINE__);
    VkImage target = sc.images[index];
    VkImageLayout from = sc.layouts[index];
    const bool shot = in.screenshot;
    in.screenshot = false;
    auto r = p.frame(
        shot, [&](VkCommandBuffer cmd) { record_blit(cmd, p, target, from, sc.extent); }, acquired, rendered);
    sc.layouts[index] = VK_IMAGE_LAYOUT_PRESENT_SRC_KHR;
    if (shot) save_screenshot(p, shots++);
    VkResult pr = vk::present(d, sc, rendered, index);
    if (pr == VK_ERROR_OUT_OF_DATE_KHR || pr == VK_SUBOPTIMAL_KHR)
      recreate_swapchain(d, win, surface, sc);
    else if (pr != VK_SUCCESS)
      vk::fail("vkQueuePresentKHR", pr, __FILE__, __LINE__);
    update_title(win, p, r, title_at);
  }
}

// The session in the window: a surface, its swapchain and the frame's two semaphores around the
// frame loop, all destroyed again once the device is idle.
void present_session(const PlayerSettings& s, PlayerSession& p, GLFWwindow* win) {
  const vk::Device& d = p.device();
  VkSurfaceKHR surface;
  VK_CHECK(glfwCreateWindowSurface(d.instance, win, nullptr, &surface));
  int fw, fh;
  glfwGetFramebufferSize(win, &fw, &fh);
  vk::Swapchain sc = vk::create_swapchain(d, surface, uint32_t(fw), uint32_t(fh));
  VkSemaphoreCreateInfo si{VK_STRUCTURE_TYPE_SEMAPHORE_CREATE_INFO};
  VkSemaphore acquired, rendered;
  VK_CHECK(vkCreateSemaphore(d.device, &si, nullptr, &acquired));
  VK_CHECK(vkCreateSemaphore(d.device, &si, nullptr, &rendered));
  Input in;
  in.p = &p;
  attach_input(win, in);
  frame_loop(s, p, in, win, surface, sc, acquired, rendered);
  vkDeviceWaitIdle(d.device);
  vkDestroySemaphore(d.device, acquired, nullptr);
  vkDestroySemaphore(d.device, rendered, nullptr);
  vk::destroy_swapchain(d, sc);
  vkDestroySurfaceKHR(d.instance, surface, nullptr);
}

}  // namespace

int run_window(const PlayerSettings& s, PlayerSession::Clock::time_point start) {
  GLFWwindow* win = open_window(s);
  if (!win) return kExitNoDevice;  // no display, or no Vulkan on it
  uint32_t next = 0;
  const char** exts = glfwGetRequiredInstanceExtensions(&next);
  vk::DeviceOptions dopt;
  dopt.instance_extensions.assign(exts, exts + next);
  dopt.swapchain = true;
  {
    auto ps = PlayerSession::create(s, dopt, start);
    if (!ps) {
      std::fprintf(stderr, "sokudo-play: %s\n", ps.status().to_string().c_str());
      glfwDestroyWindow(win);
      glfwTerminate();
      return play_exit_code(ps.status());
    }
    present_session(s, *ps.value(), win);
  }
  glfwDestroyWindow(win);
  glfwTerminate();
  return kExitOk;
}

}  // namespace sokudo
