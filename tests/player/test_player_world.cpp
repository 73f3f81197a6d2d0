// The player in world space and its lighting, through the built binary on lavapipe, against
// independent numpy references (tests/scripts/world_reference.py): anisotropic voxels drawn with
// their physical shape on the image's world-space pixel grid, opacity per world length, and the
// highlight of the documented lighting model where it must be.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <string>
#include <vector>

#include "tests/player/player_test_env.h"
#include "tests/support/test_support.h"

using sokudo::test::play;
using sokudo::test::RunResult;
using sokudo::test::TempDir;

namespace {

RunResult reference(const std::vector<std::string>& args) {
  RunResult r = sokudo::test::run_python("world_reference.py", args);
  sokudo::test::report_figure(r.out);
  return r;
}

// A mixed scene's surface (the volume hidden by its window, so the mesh alone is drawn with the
// volume's camera) against the volume's own silhouette, from +z, +x (ortho) and iso: they must
// overlap (IoU >= 0.97) when `match`, and must not otherwise.
void expect_registered(const TempDir& d, const std::string& sok, bool match) {
  for (const std::vector<std::string>& view :
       {std::vector<std::string>{"--view", "+z", "--ortho"}, std::vector<std::string>{"--view", "+x", "--ortho"},
        std::vector<std::string>{"--view", "iso"}}) {
    std::vector<std::string> common = {"--headless", sok, "--mode", "mip", "--size", "128x128"};
    common.insert(common.end(), view.begin(), view.end());
    auto surface = common, volume = common;
    surface.insert(surface.end(), {"--window", "250:255", "--out", d.file("s.png")});
    volume.insert(volume.end(), {"--only", "volume", "--window", "0:255", "--out", d.file("v.png")});
    ASSERT_EQ(play(surface).exit_code, 0);
    ASSERT_EQ(play(volume).exit_code, 0);
    auto r = reference({"registered", d.file("s.png"), d.file("v.png"), "0.97"});
    if (match)
      EXPECT_EQ(r.exit_code, 0) << sok << " " << view[1] << ": " << r.out << r.err;
    else
      EXPECT_NE(r.exit_code, 0) << "should not match: " << sok << " " << view[1] << ": " << r.out;
  }
}

}  // namespace

TEST(PlayerWorld, OrthoMipOfAnisotropicVoxelsMatchesNumpyOnTheWorldPixelGrid) {
  // Spacing 0.5 x 1 x 3: the 48 x 40 x 16 voxels span 24 x 40 x 48 world units, so each axis view
  // has its own aspect; the square and the wide images fit it inside (letterbox, pillarbox).
  TempDir d;
  ASSERT_EQ(reference({"smooth", d.file("s.raw"), "48", "40", "16"}).exit_code, 0);
  auto r = sokudo::test::run_sokudo({"volume", d.file("s.raw"), "--dims", "48,40,16", "--dtype", "u8", "--spacing",
                                     "0.5,1,3", "-o", d.file("s.sok"), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const std::string view : {"+z", "+x", "+y"}) {
    for (const std::string size : {"96x96", "120x64"}) {
      r = play({"--headless", d.file("s.sok"), "--view", view, "--ortho", "--mode", "mip", "--no-jitter", "--window",
                "0:255", "--size", size, "--out", d.file("m.png")});
      ASSERT_EQ(r.exit_code, 0) << r.err;
      r = reference(
          {"aniso-mip", d.file("s.raw"), "48", "40", "16", "0.5", "1", "3", view, d.file("m.png"), "0", "255", "2"});
      EXPECT_EQ(r.exit_code, 0) << view << " " << size << ": " << r.out << r.err;
    }
  }
}

TEST(PlayerWorld, OpacityFollowsWorldLengthNotTheVoxelCount) {
  // One physical ball sampled 1 x 1 x 1 and 1 x 1 x 2: a ray along z crosses half as many voxels
  // of the second, and must still gather the same opacity (--step counts the smallest spacing).
  TempDir d;
  auto r = sokudo::test::run_python("player_images.py", {"ball-nifti", "64", "64", "64", "1", d.file("iso.nii")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = sokudo::test::run_python("player_images.py", {"ball-nifti", "64", "64", "32", "2", d.file("ani.nii")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const std::string n : {"iso", "ani"}) {
    r = sokudo::test::run_sokudo({"volume", d.file(n + ".nii"), "-o", d.file(n + ".sok"), "-q"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  for (const std::vector<std::string>& view :
       {std::vector<std::string>{"--view", "+z", "--ortho"}, std::vector<std::string>{"--view", "iso"}}) {
    for (const std::string n : {"iso", "ani"}) {
      std::vector<std::string> args = {"--headless",
                                       d.file(n + ".sok"),
                                       "--mode",
                                       "dvr",
                                       "--tf",
                                       "grey",
                                       "--window",
                                       "0:600",
                                       "--size",
                                       "96x96",
                                       "--no-jitter",
                                       "--out",
                                       d.file(n + ".png")};
      args.insert(args.end(), view.begin(), view.end());
      r = play(args);
      ASSERT_EQ(r.exit_code, 0) << r.err;
    }
    // The ball's interior (eroded 3 pixels: its z-quantised rim differs between the samplings).
    r = reference({"interior-diff", d.file("iso.png"), d.file("ani.png"), "5", "16"});
    EXPECT_EQ(r.exit_code, 0) << view[1] << ": " << r.out << r.err;
  }
}

TEST(PlayerWorld, ARotatedNiftiIsDrawnThroughItsSformLikeNibabelResamplesIt) {
  // The sform turns the block 30 degrees about z and 20 about x: the +z ortho MIP must show it as
  // nibabel + scipy resample it into axis-aligned world space (silhouette IoU >= 0.98), and the
  // same view must fail to match when drawn axis-aligned (the check can fail).
  TempDir d;
  auto r = sokudo::test::run_python("geometry_reference.py", {"rotated", d.file("rot.nii")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = sokudo::test::run_sokudo({"volume", d.file("rot.nii"), "-o", d.file("rot.sok"), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const std::string size : {"128x128", "160x96"}) {
    r = play({"--headless", d.file("rot.sok"), "--view", "+z", "--ortho", "--mode", "mip", "--window", "0:255",
              "--no-jitter", "--size", size, "--out", d.file("m.png")});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    r = reference({"rotated-mip", d.file("rot.nii"), d.file("m.png"), "100", "0.98"});
    EXPECT_EQ(r.exit_code, 0) << size << ": " << r.out << r.err;
  }
  // The same voxels with the sform's rotation taken out (--spacing drops nothing but the map).
  r = sokudo::test::run_sokudo({"volume", d.file("rot.nii"), "--format", "raw", "--dims", "48,32,24", "--dtype", "u8",
                                "--offset", "352", "--spacing", "1,1.5,2", "-o", d.file("flat.sok"), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = play({"--headless", d.file("flat.sok"), "--view", "+z", "--ortho", "--mode", "mip", "--window", "0:255",
            "--no-jitter", "--size", "128x128", "--out", d.file("flat.png")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(reference({"rotated-mip", d.file("rot.nii"), d.file("flat.png"), "100", "0.98"}).exit_code, 0);
}

TEST(PlayerWorld, ASurfaceFromTheSameScanLiesOnTheVolume) {
  // A ball scanned with voxels 0.5 x 1 x 2 from origin (10, 20, 30), and the sphere mesh of its
  // surface in the same world coordinates: from every view the surface covers the volume's
  // silhouette (the volume's window hides it in the mixed picture, leaving the surface alone, drawn
  // with the volume's camera). Without the origin the two part, so the check can fail.
  TempDir d;
  ASSERT_EQ(reference({"world-ball", d.file("b.raw")}).exit_code, 0);
  auto r = sokudo::test::run_python("mesh_scene.py", {"sphere", "26", "44", "54", "12", d.file("s.obj")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const std::string origin : {"10,20,30", "0,0,0"}) {
    const std::string sok = d.file("scene" + origin.substr(0, 1) + ".sok");
    r = sokudo::test::run_sokudo({"volume", d.file("b.raw"), "--dims", "64,48,24", "--dtype", "u8", "--spacing",
                                  "0.5,1,2", "--origin", origin, "-o", sok, "-q"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    ASSERT_EQ(sokudo::test::run_sokudo({"mesh", d.file("s.obj"), "--append", "-o", sok, "-q"}).exit_code, 0);
    expect_registered(d, sok, origin == "10,20,30");
  }
}

TEST(PlayerWorld, ASurfaceInWorldCoordinatesLiesOnARotatedVolume) {
  // An ellipsoid in a NIfTI whose sform rotates it, and its surface mesh in world coordinates: the
  // mesh is mapped into the volume's own frame (rotation, then spacing) and covers the volume's
  // silhouette from every view; the same voxels without the rotation do not match it.
  TempDir d;
  ASSERT_EQ(reference({"rotated-ellipsoid", d.file("e.nii"), d.file("e.obj")}).exit_code, 0);
  auto r = sokudo::test::run_sokudo({"volume", d.file("e.nii"), "-o", d.file("rot.sok"), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = sokudo::test::run_sokudo({"volume", d.file("e.nii"), "--format", "raw", "--dims", "48,40,32", "--dtype", "u8",
                                "--offset", "352", "--spacing", "1,1.5,2", "-o", d.file("flat.sok"), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const std::string n : {"rot", "flat"}) {
    ASSERT_EQ(sokudo::test::run_sokudo({"mesh", d.file("e.obj"), "--append", "-o", d.file(n + ".sok"), "-q"}).exit_code,
              0);
    expect_registered(d, d.file(n + ".sok"), n == "rot");
  }
}

TEST(PlayerShading, TheHighlightLiesWhereTheLightsReflectionPredicts) {
  // A 64^3 ball whose edge crosses the LUT's opacity step at radius 25.64 voxels (2 pixels per
  // voxel), drawn opaque and uniformly grey, so the picture is the lighting model alone.
  TempDir d;
  ASSERT_EQ(reference({"ball", d.file("b.raw"), "64", "24"}).exit_code, 0);
  auto r = sokudo::test::run_sokudo(
      {"volume", d.file("b.raw"), "--dims", "64,64,64", "--dtype", "u8", "-o", d.file("b.sok"), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::string lut;
  for (int i = 0; i < 256; ++i) lut += i < 100 ? "0.6 0.6 0.6 0\n" : "0.6 0.6 0.6 1\n";
  sokudo::test::write_file(d.file("lut.txt"), lut.data(), lut.size());
  r = play({"--headless", d.file("b.sok"), "--view", "+z", "--ortho", "--mode", "dvr", "--no-jitter", "--window",
            "0:255", "--lut", d.file("lut.txt"), "--shade", "on", "--size", "128x128", "--out", d.file("b.png")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = reference({"highlight", d.file("b.png"), "51.27"});
  EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
  // Unlit, the picture is flat: no highlight to find where the model puts it.
  r = play({"--headless", d.file("b.sok"), "--view", "+z", "--ortho", "--mode", "dvr", "--no-jitter", "--window",
            "0:255", "--lut", d.file("lut.txt"), "--shade", "off", "--size", "128x128", "--out", d.file("f.png")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(reference({"highlight", d.file("f.png"), "51.27"}).exit_code, 0);
}

TEST(PlayerShading, ACadGearsFlatTopFaceIsOneColourWithTheDefaultCreaseAngle) {
  // The real gear (tests/data) seen from above: every pixel of its top face (all that an
  // orthographic view from +z shows, its rim one pixel in left out) is one colour within one level
  // with the default crease angle; smooth normals (180 degrees) average the side faces into it.
  const std::string stl = sokudo::test::test_data("meshes/gearwheel.bin.stl");
  if (stl.empty()) FAIL() << "tests/data missing";
  TempDir d;
  std::vector<uint64_t> triangles;
  for (const std::string crease : {"default", "180"}) {
    std::vector<std::string> args = {"mesh", stl, "-o", d.file(crease + ".sok"), "-q"};
    if (crease != "default") args.insert(args.end(), {"--crease-angle", crease});
    auto r = sokudo::test::run_sokudo(args);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    ASSERT_EQ(sokudo::test::run_sokudo({"verify", d.file(crease + ".sok"), "-q"}).exit_code, 0);  // spheres hold
    // Splitting adds vertices, never triangles (cones and spheres after splitting: RealMesh in
    // tests/tools/test_mesh_convert.cpp checks every triangle of this gear against them).
    r = sokudo::test::run_sokudo({"info", d.file(crease + ".sok"), "--json"});
    const auto m = nlohmann::json::parse(r.out)["objects"][0];
    triangles.push_back(m["triangles"].get<uint64_t>());
    const uint64_t split = m["split_vertices"].get<uint64_t>();
    EXPECT_EQ(split > 0, crease == "default") << split;
    r = play({"--headless", d.file(crease + ".sok"), "--view", "-z", "--ortho", "--size", "192x192", "--out",
              d.file(crease + ".png")});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    r = reference({"flat-face", d.file(crease + ".png"), "1"});
    if (crease == "default")
      EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
    else
      EXPECT_NE(r.exit_code, 0) << "smooth normals should shade the face unevenly: " << r.out;
  }
  ASSERT_EQ(triangles.size(), 2u);
  EXPECT_EQ(triangles[0], triangles[1]);
}

TEST(PlayerDemo, ThePictureShowsTheLitCtAndTheGearBesideIt) {
  // scripts/demo's scene at a small size (scripts/make-samples.py, the same converter and player
  // flags): the gear's flat face (its part colour) and the CT (grey bone) are both in the picture.
  TempDir d;
  const std::string samples = sokudo::test::test_scripts_dir() + "/../../scripts/make-samples.py";
  auto r = sokudo::test::run_command(sokudo::test::env_or("SOKUDO_PYTHON", "python3") + " " +
                                     sokudo::test::shell_quote(samples) + " " + d.path() + " 96");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = sokudo::test::run_sokudo({"volume", d.file("ct_96.raw"), "--dims", "96,96,96", "--dtype", "u16", "--name", "ct",
                                "--store", "u8", "--window", "auto", "--empty", "auto", "-o", d.file("demo.sok"),
                                "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = sokudo::test::run_sokudo(
      {"mesh", d.file("gear.stl"), "--name", "gear", "--append", "-o", d.file("demo.sok"), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = play({"--headless", d.file("demo.sok"), "--object", "ct", "--size", "192x192", "--mode", "dvr", "--tf", "bone",
            "--out", d.file("demo.png")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = reference({"demo", d.file("demo.png"), "300", "2000"});
  EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
}
