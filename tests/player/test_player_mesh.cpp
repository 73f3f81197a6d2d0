// Meshlet rendering through the built sokudo-play on lavapipe, checked against independent
// references (tests/scripts/mesh_scene.py): culling never changes the picture, it removes work,
// meshes occlude what lies behind them inside a volume, stereo halves are the mono views from each
// eye, and the page pool honours the budget.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include "formats/archive/mesh_format.h"
#include "tests/player/player_test_env.h"
#include "tests/support/archive_surgery.h"
#include "tests/support/test_support.h"

using sokudo::test::play;
using sokudo::test::read_json;
using sokudo::test::RunResult;
using sokudo::test::TempDir;

namespace {

RunResult scene(const std::vector<std::string>& args) { return sokudo::test::run_python("mesh_scene.py", args); }

// A sphere (radius 12 at the centre of a 64^3 volume) inside a u8 volume that holds `value` in
// z0 <= z < z1 (and an empty margin x < 4), in one archive.
std::string sphere_in_volume(const TempDir& d, const std::string& name, int z0, int z1, int value) {
  const std::string raw = d.file(name + ".raw"), obj = d.file("sphere.obj"), sok = d.file(name + ".sok");
  if (!sokudo::test::file_exists(obj)) {
    EXPECT_EQ(scene({"sphere", "32", "32", "32", "12", obj}).exit_code, 0);
  }
  auto r = scene({"slabs", "64", std::to_string(z0), std::to_string(z1), std::to_string(value), raw});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  r = sokudo::test::run_sokudo({"volume", raw, "--dims", "64,64,64", "--dtype", "u8", "-o", sok, "-q"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  r = sokudo::test::run_sokudo({"mesh", obj, "-o", sok, "--append", "-q"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return sok;
}

const std::vector<std::string> kTopDownMip = {"--headless", "--view",   "+z",   "--ortho",     "--mode",
                                              "mip",        "--step",   "1",    "--no-jitter", "--size",
                                              "64x64",      "--window", "0:255"};

std::string convert_real(const TempDir& d, const std::string& relative, const std::string& name) {
  const std::string src = sokudo::test::test_data("meshes/" + relative);
  if (src.empty() || !sokudo::test::file_exists(src)) {
    ADD_FAILURE() << "tests/data/meshes/" << relative << " is missing";
    return "";
  }
  const std::string sok = d.file(name + ".sok");
  auto r = sokudo::test::run_sokudo({"mesh", src, "-o", sok, "-q"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return sok;
}

}  // namespace

TEST(MeshCulling, ChangesNothingOnTheRealMeshesFromFarCloseAndInside) {
  TempDir d;
  const std::vector<std::pair<std::string, std::string>> meshes = {{"glmark2_bunny.obj", "bunny"},
                                                                   {"dragon_vrip_res2.ply.gz", "dragon"},
                                                                   {"gearwheel.bin.stl", "gear"},
                                                                   {"prusa_M3x10_screw.stl", "screw"}};
  int tested = 0;
  for (const auto& [file, name] : meshes) {
    const std::string sok = convert_real(d, file, name);
    if (sok.empty()) continue;
    ++tested;
    // zoom 0.6: the whole model, small; 3: close up; 8: the eye inside the model's bounding sphere.
    for (const std::string zoom : {"0.6", "3", "8"}) {
      for (const std::string view : {"iso", "-y"}) {
        const std::string a = d.file(name + "-cull.png"), b = d.file(name + "-all.png");
        const std::vector<std::string> common = {"--headless", sok, "--size", "96x96", "--zoom", zoom, "--view", view};
        auto args = common;
        args.insert(args.end(), {"--out", a, "--stats", d.file("cull.json")});
        auto r = play(args);
        ASSERT_EQ(r.exit_code, 0) << name << " zoom " << zoom << ": " << r.err;
        args = common;
        args.insert(args.end(), {"--no-cull", "--out", b, "--stats", d.file("all.json")});
        r = play(args);
        ASSERT_EQ(r.exit_code, 0) << r.err;
        r = scene({"same", a, b, "1", "0"});  // not one pixel may differ by more than 1 level
        EXPECT_EQ(r.exit_code, 0) << name << " zoom " << zoom << " view " << view << ": " << r.out;
        const auto culled = read_json(d.file("cull.json")), all = read_json(d.file("all.json"));
        // --no-cull draws every resident meshlet; from far away every page is in view and resident.
        if (zoom == "0.6") {
          EXPECT_EQ(all["meshlets_drawn"], all["meshlets_total"]) << name;
          EXPECT_EQ(all["triangles_drawn"], all["triangles_total"]) << name;
        }
        EXPECT_LE(culled["meshlets_drawn"].get<uint64_t>(), all["meshlets_drawn"].get<uint64_t>()) << name;
        // Close up, frustum and normal-cone culling remove at least half of a large model's meshlets.
        if (zoom == "3" && view == "iso" && (name == "bunny" || name == "dragon")) {
          EXPECT_LE(2 * culled["meshlets_drawn"].get<uint64_t>(), culled["meshlets_total"].get<uint64_t>())
              << name << " view " << view;
        }
      }
    }
  }
  EXPECT_EQ(tested, int(meshes.size())) << "real meshes missing from tests/data/meshes";
}

TEST(MeshScene, SphereShadedWithHeadLightMatchesAnalyticPhong) {
  TempDir d;
  const std::string sok = sphere_in_volume(d, "empty", 0, 0, 0);
  auto args = kTopDownMip;
  args.insert(args.end(), {sok, "--out", d.file("e.png")});
  auto r = play(args);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = scene({"phong", d.file("e.png"), "32", "32", "12"});
  EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
}

TEST(MeshScene, SphereInsideVolumeHidesWhatLiesBehindIt) {
  TempDir d;
  const std::string empty = sphere_in_volume(d, "empty", 0, 0, 0);
  const std::string back = sphere_in_volume(d, "back", 44, 64, 200);   // behind the sphere (+z view)
  const std::string front = sphere_in_volume(d, "front", 0, 16, 100);  // in front of it
  for (const auto& [sok, png] : {std::pair{empty, "e.png"}, {back, "b.png"}, {front, "f.png"}}) {
    auto args = kTopDownMip;
    args.insert(args.end(), {sok, "--out", d.file(png)});
    auto r = play(args);
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  auto r = scene({"occlusion", d.file("b.png"), d.file("e.png"), "32", "32", "12", "0", "200"});
  EXPECT_EQ(r.exit_code, 0) << "behind: " << r.out << r.err;
  r = scene({"occlusion", d.file("f.png"), d.file("e.png"), "32", "32", "12", "100", "100"});
  EXPECT_EQ(r.exit_code, 0) << "in front: " << r.out << r.err;
  // Perspective, DVR and MIP: wherever the surface shows in the empty volume it shows unchanged
  // with the slab behind it.
  for (const std::string mode : {"mip", "dvr"}) {
    for (const auto& [sok, png] : {std::pair{empty, "pe.png"}, {back, "pb.png"}}) {
      r = play({"--headless", sok, "--view", "+z", "--mode", mode, "--tf", "bone", "--window", "0:255", "--size",
                "96x96", "--out", d.file(png)});
      ASSERT_EQ(r.exit_code, 0) << r.err;
    }
    r = scene({"hidden", d.file("pb.png"), d.file("pe.png")});
    EXPECT_EQ(r.exit_code, 0) << mode << ": " << r.out << r.err;
  }
}

TEST(MeshStereo, EachHalfMatchesTheMonoViewFromThatEye) {
  TempDir d;
  std::vector<std::pair<std::string, std::string>> cases;  // archive, ipd in model units
  const std::string bunny = convert_real(d, "glmark2_bunny.obj", "bunny");
  ASSERT_FALSE(bunny.empty());
  cases.push_back({bunny, "0.2"});
  cases.push_back({sphere_in_volume(d, "front", 0, 16, 100), "6"});  // mixed: both eyes ray-march
  for (const auto& [sok, ipd] : cases) {
    const double half = std::stod(ipd) / 2;
    const std::vector<std::string> common = {"--headless", sok,   "--size",   "80x64",
                                             "--mode",     "mip", "--window", "0:255"};
    auto args = common;
    args.insert(args.end(), {"--stereo", "--ipd", ipd, "--out", d.file("s.png"), "--stats", d.file("s.json")});
    auto r = play(args);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_EQ(read_json(d.file("s.json"))["views"], 2);
    args = common;
    args.insert(args.end(), {"--eye-offset", std::to_string(-half), "--out", d.file("l.png")});
    ASSERT_EQ(play(args).exit_code, 0);
    args = common;
    args.insert(args.end(), {"--eye-offset", std::to_string(half), "--out", d.file("r.png")});
    ASSERT_EQ(play(args).exit_code, 0);
    r = scene({"halves", d.file("s.png"), d.file("l.png"), d.file("r.png")});
    EXPECT_EQ(r.exit_code, 0) << sok << ": " << r.out << r.err;
  }
}

TEST(MeshStreaming, PagesStreamUnderABudgetSmallerThanTheMesh) {
  TempDir d;
  const std::string sok = convert_real(d, "dragon_vrip_res2.ply.gz", "dragon");
  if (sok.empty()) FAIL() << "tests/data missing";
  const std::vector<std::string> view = {"--headless", sok, "--size", "96x96", "--zoom", "8", "--view", "iso"};
  auto run = [&](const std::string& name, std::vector<std::string> extra) {
    auto args = view;
    extra.insert(extra.end(), {"--out", d.file(name + ".png"), "--stats", d.file(name + ".json")});
    args.insert(args.end(), extra.begin(), extra.end());
    auto r = play(args);
    EXPECT_EQ(r.exit_code, 0) << name << ": " << r.err;
    return read_json(d.file(name + ".json"));
  };
  // The reference under the default budget: every page of the close-up resident.
  const auto full = run("full", {});
  const uint64_t slot = full["page_slot_bytes"].get<uint64_t>(), total = full["pages_total"].get<uint64_t>(),
                 visible = full["pages_visible"].get<uint64_t>();
  ASSERT_LT(visible + 4, total) << "the close-up should need only part of the mesh";
  // The pool grows by one page per page of budget: find the budget whose pool holds the view and
  // half of the rest, less than the whole mesh.
  auto mib = [](uint64_t b) { return std::to_string(double(b) / 1048576.0); };
  const uint64_t b1 = full["gpu_bytes_peak"].get<uint64_t>();
  const auto probe = run("probe", {"--budget", mib(b1), "--max-frames", "400"});
  const int64_t cap1 = probe["pages_capacity"].get<int64_t>();
  const int64_t target = int64_t(visible + (total - visible) / 2);
  const uint64_t budget = uint64_t(int64_t(b1) + (target - cap1) * int64_t(slot));
  // Along an orbit that evicts pages unseen for two frames and re-streams them.
  const auto orbit =
      run("orbit", {"--budget", mib(budget), "--frames", "25", "--orbit", "15", "--evict-after", "2", "--settle"});
  EXPECT_LT(orbit["pages_capacity"].get<uint64_t>(), total);
  EXPECT_GE(orbit["pages_capacity"].get<uint64_t>(), visible);
  EXPECT_LE(orbit["gpu_bytes_peak"].get<uint64_t>(), orbit["budget_bytes"].get<uint64_t>());
  EXPECT_GT(orbit["pages_uploaded"].get<uint64_t>(), orbit["pages_capacity"].get<uint64_t>()) << "nothing re-streamed";
  EXPECT_GT(orbit["pages_reuploaded"].get<uint64_t>(), 0u) << "nothing re-streamed";
  // After a full turn (frames 2..25 turn 15 degrees each) the view is the first one again.
  auto r = scene({"same", d.file("orbit.png"), d.file("full.png"), "1", "0"});
  EXPECT_EQ(r.exit_code, 0) << r.out;
}

TEST(MeshStats, ReportsMeshletAndTriangleCounts) {
  TempDir d;
  const std::string sok = sphere_in_volume(d, "back", 44, 64, 200);
  auto args = kTopDownMip;
  args.insert(args.end(), {sok, "--stats", d.file("s.json")});
  auto r = play(args);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = read_json(d.file("s.json"));
  for (const char* k : {"meshlets_total", "meshlets_drawn", "triangles_drawn", "renderer", "mesh_renderer",
                        "gpu_bytes_peak", "budget_bytes"})
    EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_GT(j["meshlets_drawn"].get<uint64_t>(), 0u);
  EXPECT_LE(j["meshlets_drawn"].get<uint64_t>(), j["meshlets_total"].get<uint64_t>());
  // Seen from +z, the sphere's far half faces away: normal-cone culling drops meshlets there.
  EXPECT_LT(j["meshlets_drawn"].get<uint64_t>(), j["meshlets_total"].get<uint64_t>());
  // The registry's choice: the hardware pair where the driver has it (Mesa 25), else the portable one.
  const bool hw = sokudo::test::suite_driver() == sokudo::test::Driver::kMesa25;
  EXPECT_EQ(j["renderer"], hw ? "sparse" : "atlas");
  EXPECT_EQ(j["mesh_renderer"], hw ? "meshlet-mesh-shader" : "meshlet-compute");
}

TEST(MeshPlayer, StereoInAWindowIsRefusedClearly) {
  TempDir d;
  const std::string sok = sphere_in_volume(d, "empty", 0, 0, 0);
  auto r = play({sok, "--stereo"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("--stereo"), std::string::npos) << r.err;
}

TEST(MeshFaults, DamagedPageIsLeftOutLoggedOnceAndRenderingGoesOn) {
  TempDir d;
  const std::string sok = convert_real(d, "glmark2_bunny.obj", "bunny");
  if (sok.empty()) FAIL() << "tests/data missing";
  auto a = sokudo::test::load_archive(sok);
  const auto secs = a.sections_of_type(uint32_t(sokudo::sok::MeshSection::kMeshPages));
  ASSERT_EQ(secs.size(), 1u);
  const auto sec = a.section(secs[0]);
  ASSERT_GE(sec.count, 2u);
  // Flip a byte inside page 1's payload: its checksum no longer matches.
  sokudo::sok::MeshPageRecord page;
  std::memcpy(&page, a.bytes.data() + sec.offset + sizeof(page), sizeof(page));
  a.bytes[page.offset + page.stored_size / 2] ^= 0x5a;
  sokudo::test::save_archive(sok, a);
  auto r = play({"--headless", sok, "--size", "64x64", "--frames", "6", "--orbit", "20", "--out", d.file("m.png"),
                 "--stats", d.file("m.json")});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  size_t n = 0;
  for (size_t p = r.err.find("unreadable"); p != std::string::npos; p = r.err.find("unreadable", p + 1)) ++n;
  EXPECT_EQ(n, 1u) << r.err;
  EXPECT_NE(r.err.find("mesh page #1 "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("checksum"), std::string::npos) << r.err;
  const auto j = read_json(d.file("m.json"));
  EXPECT_EQ(j["pages_resident"].get<uint64_t>() + 1, j["pages_total"].get<uint64_t>());
}

TEST(MeshPlayer, TheValidationLayerReportsNothing) {
  // Meshes alone, a mixed scene in every mode (lit and unlit), the volume alone, stereo, and page
  // streaming under a small budget, each with VK_LAYER_KHRONOS_validation (scripts/setup installs
  // it; the player says so when it is missing, and that fails the test: a missing layer would
  // report nothing). The layer's object tracker also reports every Vulkan object of ours left at
  // vkDestroyDevice (a pipeline left undestroyed fails here: tried), which LeakSanitizer cannot
  // see past its lavapipe suppression (tests/player/lsan.supp).
  TempDir d;
  const std::string mixed = sphere_in_volume(d, "front", 0, 16, 100);
  auto r = sokudo::test::run_sokudo({"mesh", d.file("sphere.obj"), "-o", d.file("m.sok"), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::vector<std::vector<std::string>> runs = {
      {d.file("m.sok")},
      {d.file("m.sok"), "--stereo", "--no-cull"},
      {mixed, "--mode", "dvr"},
      {mixed, "--mode", "dvr", "--tf", "grey", "--shade", "on"},
      {mixed, "--only", "volume", "--mode", "iso"},
      {mixed, "--mode", "mip"},
      {mixed, "--mode", "iso"},
      {mixed, "--stereo", "--mode", "mip"},
      {d.file("m.sok"), "--zoom", "6", "--frames", "8", "--orbit", "40", "--evict-after", "1"},
  };
  for (const auto& extra : runs) {
    std::vector<std::string> args = {"--headless", "--validation", "--size", "48x48", "--out", d.file("v.png")};
    args.insert(args.end(), extra.begin(), extra.end());
    r = play(args);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    EXPECT_EQ((r.out + r.err).find("Validation Error"), std::string::npos) << extra.back() << ": " << r.out << r.err;
    EXPECT_EQ(r.err.find("is not installed"), std::string::npos) << r.err;
  }
}
