// The hardware paths against the portable ones, through the built sokudo-play on Mesa 25.0
// lavapipe (scripts/setup-mesa25; a missing prefix fails every test here): `sparse` residency
// against `atlas` and `meshlet-mesh-shader` against `meshlet-compute`, each pair on the same
// driver, so the only difference is the path. Images must agree within one grey level (the
// references are the portable paths, which the rest of the suite checks against numpy), and so
// must the meshlet counts; budgets are never exceeded; failures of sparse memory fall back to
// coarser levels. The rest of the player suites run on this driver too (ctest's mesa25.* copies).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <cstdlib>
#include <string>
#include <vector>

#include "tests/player/player_test_env.h"
#include "tests/support/test_support.h"

using sokudo::test::Driver;
using sokudo::test::read_json;
using sokudo::test::RunResult;
using sokudo::test::TempDir;
namespace test = sokudo::test;

namespace {

RunResult images(const std::vector<std::string>& args) { return test::run_python("player_images.py", args); }
RunResult scene(const std::vector<std::string>& args) { return test::run_python("mesh_scene.py", args); }

// A file of tests/data converted with `sokudo volume|mesh`.
std::string real(const TempDir& d, const std::string& command, const std::string& relative, const std::string& name) {
  const std::string src = test::test_data(relative);
  if (!test::file_exists(src)) {
    ADD_FAILURE() << "tests/data/" << relative << " is missing";
    return "";
  }
  const std::string sok = d.file(name + ".sok");
  auto r = test::run_sokudo({command, src, "-o", sok, "-q"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return sok;
}

struct Frame {
  RunResult run;
  nlohmann::json stats;
  std::string png;
};

// One headless run on Mesa 25 lavapipe with `renderer` forced ("" = the registry's choice),
// writing NAME.png and NAME.json; a complete frame (exit 0) is required.
Frame render(const TempDir& d, const std::string& name, const std::string& renderer, std::vector<std::string> args,
             const std::string& fault = "") {
  Frame f;
  f.png = d.file(name + ".png");
  args.insert(args.begin(), "--headless");
  if (!renderer.empty()) args.insert(args.end(), {"--renderer", renderer});
  args.insert(args.end(), {"--out", f.png, "--stats", d.file(name + ".json")});
  f.run = test::play_on(Driver::kMesa25, args, fault);
  EXPECT_EQ(f.run.exit_code, 0) << name << ": " << f.run.err;
  if (f.run.exit_code == 0) f.stats = read_json(d.file(name + ".json"));
  return f;
}

void expect_same_image(const Frame& a, const Frame& b, const std::string& what) {
  auto r = images({"diff", a.png, b.png, "1"});
  EXPECT_EQ(r.exit_code, 0) << what << ": " << r.out << r.err;
}

// sparse and atlas on the same archive and view: the same picture within one grey level at the
// same level of detail, each within its budget.
void expect_sparse_matches_atlas(const TempDir& d, const std::string& sok, const std::string& what,
                                 const std::vector<std::string>& view) {
  std::vector<std::string> args = {sok};
  args.insert(args.end(), view.begin(), view.end());
  const Frame a = render(d, "atlas", "atlas", args), s = render(d, "sparse", "sparse", args);
  if (a.stats.is_null() || s.stats.is_null()) return;
  EXPECT_EQ(s.stats["renderer"], "sparse") << what;
  EXPECT_EQ(a.stats["renderer"], "atlas") << what;
  EXPECT_EQ(s.stats["lod_bias"], a.stats["lod_bias"]) << what;
  for (const Frame* f : {&a, &s})
    EXPECT_LE(f->stats["gpu_bytes_peak"].get<uint64_t>(), f->stats["budget_bytes"].get<uint64_t>()) << what;
  expect_same_image(a, s, what);
}

const std::vector<std::vector<std::string>> kModes = {
    {"--mode", "dvr", "--tf", "bone"}, {"--mode", "mip"}, {"--mode", "iso"}};

}  // namespace

TEST(HardwareRegistry, Mesa25OffersBothHardwarePathsAndSaysWhyStereoMeshShadersDoNot) {
  auto r = test::play_on(Driver::kMesa25, {"--list-renderers"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("driver llvmpipe Mesa 25.0"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("sparse  priority 20  supported: yes"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("meshlet-mesh-shader  priority 20  supported: yes"), std::string::npos) << r.out;
  // maxMeshMultiviewViewCount is 0 on lavapipe: the list says stereo takes the compute path.
  EXPECT_NE(r.out.find("--stereo: no multiviewMeshShader"), std::string::npos) << r.out;
}

// lavapipe is a CPU device: unless SOKUDO_HARDWARE_FIRST=1 (which these suites set), the registry
// ranks the portable renderers first there and says so; `--renderer a,b` forces one per kind and
// `auto` is the registry's choice.
TEST(HardwareRegistry, ACpuDeviceRanksThePortablePathsFirstAndRendererNamesOnePerKind) {
  TempDir d;
  const std::string sok = real(d, "volume", "volumes/ch2better.nii.gz", "mri");
  ASSERT_EQ(
      test::run_sokudo({"mesh", test::test_data("meshes/glmark2_bunny.obj"), "-o", sok, "--append", "-q"}).exit_code,
      0);
  const std::string env = test::driver_env(Driver::kMesa25) + "SOKUDO_HARDWARE_FIRST=0 ";
  const std::string play = env + test::shell_quote(test::env_or("SOKUDO_PLAY", "sokudo-play"));
  auto r = test::run_command(play + " --list-renderers");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_LT(r.out.find("atlas  priority 10"), r.out.find("sparse  priority 20 (CPU device: after the portable ones)"))
      << r.out;
  const std::vector<std::pair<std::string, std::vector<std::string>>> cases = {
      {"", {"atlas", "meshlet-compute"}},
      {" --renderer auto", {"atlas", "meshlet-compute"}},
      {" --renderer sparse,meshlet-mesh-shader", {"sparse", "meshlet-mesh-shader"}},
      {" --renderer meshlet-mesh-shader", {"atlas", "meshlet-mesh-shader"}}};
  for (const auto& [flags, want] : cases) {
    r = test::run_command(play + " " + test::shell_quote(sok) + " --headless --size 32x32 --stats " +
                          test::shell_quote(d.file("s.json")) + flags);
    ASSERT_EQ(r.exit_code, 0) << flags << ": " << r.err;
    const auto j = read_json(d.file("s.json"));
    EXPECT_EQ(j["renderer"], want[0]) << flags;
    EXPECT_EQ(j["mesh_renderer"], want[1]) << flags;
  }
  r = test::run_command(play + " " + test::shell_quote(sok) + " --headless --size 32x32 --renderer atlas,bogus");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("unknown renderer 'bogus'"), std::string::npos) << r.err;
}

// Generated volumes (brick-aligned and not, half empty) and a real MRI, in dvr, mip and iso.
TEST(HardwareSparse, MatchesAtlasInEveryModeOnGeneratedAndRealVolumes) {
  TempDir d;
  const std::vector<std::pair<std::string, std::string>> volumes = {
      {test::generated_archive(d, "smooth", 150, 70, 45), "smooth 150x70x45"},
      {test::generated_archive(d, "sphere", 128, 64, 64), "sphere 128x64x64"},
      {real(d, "volume", "volumes/ch2better.nii.gz", "ch2"), "ch2better (real MRI)"}};
  for (const auto& [sok, name] : volumes)
    for (const auto& mode : kModes) {
      std::vector<std::string> view = {"--size", "64x64"};
      view.insert(view.end(), mode.begin(), mode.end());
      expect_sparse_matches_atlas(d, sok, name + " " + mode[1], view);
    }
}

// A budget smaller than the volume, close up along an orbit that evicts bricks unseen for two
// frames: sparse unbinds and re-binds pages (pool reuse), coarsens as atlas does, never exceeds
// the budget, completes every view (--settle), and ends on the same picture as atlas.
TEST(HardwareSparse, UnderABudgetSmallerThanTheVolumeRebindsCoarsensAndMatchesAtlas) {
  TempDir d;
  const std::string sok = test::generated_archive(d, "smooth", 256, 128, 128);  // 64 level-0 bricks, 8 MiB as R16
  const std::vector<std::string> common = {sok,      "--size",   "96x96",         "--zoom", "5",
                                           "--mode", "dvr",      "--frames",      "10",     "--orbit",
                                           "36",     "--settle", "--evict-after", "2"};
  for (const std::string budget : {"5", "7"}) {
    auto args = common;
    args.insert(args.end(), {"--budget", budget});
    const Frame a = render(d, "atlas", "atlas", args), s = render(d, "sparse", "sparse", args);
    if (a.stats.is_null() || s.stats.is_null()) continue;
    const auto& j = s.stats;
    EXPECT_LE(j["gpu_bytes_peak"].get<uint64_t>(), j["budget_bytes"].get<uint64_t>()) << budget;
    if (budget == "7") {  // room for part of level 0: the orbit moves through it
      EXPECT_GT(j["bricks_reuploaded"].get<uint64_t>(), 0u) << "nothing evicted and re-bound";
    }
    EXPECT_EQ(j["lod_bias"], a.stats["lod_bias"]) << budget;
    EXPECT_GT(j["lod_bias"].get<double>(), 0.0) << "budget " << budget << " should force a coarser level";
    expect_same_image(a, s, "budget " + budget);
  }
}

// Both time steps of a real 4D fMRI series.
TEST(HardwareSparse, MatchesAtlasAtEveryTimeStepOfA4DArchive) {
  TempDir d;
  const std::string sok = real(d, "volume", "volumes4d/example4d.nii.gz", "fmri");
  ASSERT_FALSE(sok.empty());
  for (const std::string t : {"0", "1"})
    expect_sparse_matches_atlas(d, sok, "t=" + t, {"--size", "64x64", "--mode", "mip", "--time", t});
}

// SOKUDO_PLAY_FAULT: the second page-pool allocation, or the third batch of page binds, fails
// with VK_ERROR_OUT_OF_DEVICE_MEMORY. The run goes on (logged once), completes its frame, and
// the bricks left without pages are drawn from coarser levels (the coarsest is streamed first):
// no hole, and less error against the unfaulted picture than one drawn wholly from the coarsest.
TEST(HardwareSparse, FailedPoolAllocationOrBindDrawsFromCoarserLevelsAndIsLoggedOnce) {
  TempDir d;
  const std::string sok = test::generated_archive(d, "smooth", 256, 128, 128);
  const std::vector<std::string> args = {sok, "--size", "96x96", "--zoom", "3", "--mode", "mip", "--budget", "24"};
  const Frame ref = render(d, "ref", "sparse", args);
  auto coarse_args = args;
  coarse_args.insert(coarse_args.end(), {"--lod-bias", "16"});  // all from the coarsest level
  const Frame coarse = render(d, "coarse", "sparse", coarse_args);
  ASSERT_FALSE(ref.stats.is_null());
  ASSERT_EQ(ref.stats["lod_bias"], 0.0) << "the reference must fit the budget at the view's own level";
  const std::vector<std::pair<std::string, std::string>> faults = {
      {"pool-oom:2", "sparse page pool allocation failed (VK_ERROR_OUT_OF_DEVICE_MEMORY)"},
      {"bind:3", "vkQueueBindSparse failed (VK_ERROR_OUT_OF_DEVICE_MEMORY)"}};
  for (const auto& [fault, message] : faults) {
    const Frame f = render(d, "fault", "sparse", args, fault);
    size_t n = 0;
    for (size_t p = f.run.err.find(message); p != std::string::npos; p = f.run.err.find(message, p + 1)) ++n;
    EXPECT_EQ(n, 1u) << fault << ": " << f.run.err;
    if (f.stats.is_null()) continue;
    if (fault == "bind:3") {  // the batch held bricks: they were left out (the slots they freed refill)
      const size_t at = f.run.err.find("): ", f.run.err.find(message));
      EXPECT_GT(std::atoi(f.run.err.c_str() + at + 3), 0) << f.run.err;
    } else {  // no pool after the first: fewer bricks resident for the rest of the session
      EXPECT_LT(f.stats["bricks_resident"].get<uint64_t>(), ref.stats["bricks_resident"].get<uint64_t>()) << f.run.err;
    }
    auto r = images({"coarser", f.png, ref.png, coarse.png});
    EXPECT_EQ(r.exit_code, 0) << fault << ": " << r.out << r.err;
  }
}

// The real meshes from far, close up and from inside, culling on and off: the mesh-shader path
// draws the same picture and the same meshlets as the compute path.
TEST(HardwareMesh, MeshShaderMatchesComputeOnRealMeshesFarCloseAndInside) {
  TempDir d;
  const std::vector<std::pair<std::string, std::string>> meshes = {{"meshes/glmark2_bunny.obj", "bunny"},
                                                                   {"meshes/dragon_vrip_res2.ply.gz", "dragon"},
                                                                   {"meshes/gearwheel.bin.stl", "gear"}};
  for (const auto& [file, name] : meshes) {
    const std::string sok = real(d, "mesh", file, name);
    if (sok.empty()) continue;
    for (const std::string zoom : {"0.6", "3", "8"})
      for (bool cull : {true, false}) {
        std::vector<std::string> args = {sok, "--size", "96x96", "--zoom", zoom, "--view", "iso"};
        if (!cull) args.push_back("--no-cull");
        const std::string what = name + " zoom " + zoom + (cull ? "" : " --no-cull");
        const Frame c = render(d, "compute", "meshlet-compute", args);
        const Frame m = render(d, "mesh-shader", "meshlet-mesh-shader", args);
        if (c.stats.is_null() || m.stats.is_null()) continue;
        EXPECT_EQ(m.stats["mesh_renderer"], "meshlet-mesh-shader") << what;
        EXPECT_EQ(m.stats["meshlets_drawn"], c.stats["meshlets_drawn"]) << what;
        EXPECT_EQ(m.stats["triangles_drawn"], c.stats["triangles_drawn"]) << what;
        EXPECT_GT(m.stats["meshlets_drawn"].get<uint64_t>(), 0u) << what;
        auto r = scene({"same", c.png, m.png, "1", "0"});
        EXPECT_EQ(r.exit_code, 0) << what << ": " << r.out;
      }
  }
}

// Stereo needs multiview in the mesh stage, which lavapipe lacks: the registry's choice falls to
// the compute path, and forcing the mesh-shader path is refused with the reason.
TEST(HardwareMesh, StereoTakesTheComputePathWithoutMeshShaderMultiview) {
  TempDir d;
  const std::string sok = real(d, "mesh", "meshes/gearwheel.bin.stl", "gear");
  ASSERT_FALSE(sok.empty());
  const Frame f = render(d, "stereo", "", {sok, "--size", "64x32", "--stereo"});
  if (!f.stats.is_null()) {
    EXPECT_EQ(f.stats["mesh_renderer"], "meshlet-compute");
  }
  auto r = test::play_on(Driver::kMesa25,
                         {"--headless", sok, "--stereo", "--renderer", "meshlet-mesh-shader", "--size", "64x32"});
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.err.find("no multiviewMeshShader"), std::string::npos) << r.err;
}

// A mixed scene (a sphere inside a volume): the registry's choice on Mesa 25 (sparse +
// meshlet-mesh-shader, the ray march reading the mesh pass's depth) draws what the portable
// pair draws on the system's driver, in every mode.
TEST(HardwareMixed, DefaultHardwarePairMatchesThePortablePairOnTheSystemDriver) {
  TempDir d;
  const std::string raw = d.file("v.raw"), obj = d.file("sphere.obj"), sok = d.file("mixed.sok");
  ASSERT_EQ(scene({"sphere", "32", "32", "32", "12", obj}).exit_code, 0);
  ASSERT_EQ(scene({"slabs", "64", "0", "40", "120", raw}).exit_code, 0);
  ASSERT_EQ(test::run_sokudo({"volume", raw, "--dims", "64,64,64", "--dtype", "u8", "-o", sok, "-q"}).exit_code, 0);
  ASSERT_EQ(test::run_sokudo({"mesh", obj, "-o", sok, "--append", "-q"}).exit_code, 0);
  for (const auto& mode : kModes) {
    std::vector<std::string> args = {sok, "--size", "64x64", "--window", "0:255"};
    args.insert(args.end(), mode.begin(), mode.end());
    const Frame hw = render(d, "hw", "", args);
    auto sys_args = args;
    sys_args.insert(sys_args.begin(), "--headless");
    sys_args.insert(sys_args.end(), {"--out", d.file("portable.png"), "--stats", d.file("portable.json")});
    auto r = test::play_on(Driver::kSystem, sys_args);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    if (hw.stats.is_null()) continue;
    EXPECT_EQ(hw.stats["renderer"], "sparse") << mode[1];
    EXPECT_EQ(hw.stats["mesh_renderer"], "meshlet-mesh-shader") << mode[1];
    const auto portable = read_json(d.file("portable.json"));
    EXPECT_EQ(portable["renderer"], "atlas");
    EXPECT_EQ(portable["mesh_renderer"], "meshlet-compute");
    EXPECT_EQ(hw.stats["meshlets_drawn"], portable["meshlets_drawn"]) << mode[1];
    r = images({"diff", hw.png, d.file("portable.png"), "1"});
    EXPECT_EQ(r.exit_code, 0) << mode[1] << ": " << r.out;
  }
}
