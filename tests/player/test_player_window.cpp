// The window path under Xvfb: opens the window, renders frames, screenshots the X screen with
// ImageMagick's `import -window root` and checks the picture is not blank.
#include <gtest/gtest.h>

#include <string>

#include "tests/player/player_test_env.h"
#include "tests/support/test_support.h"

using sokudo::test::TempDir;

namespace {

// Opens `archive` (inside dir) in a window on a private Xvfb display, renders 12 frames,
// screenshots the screen into dir/shot.png and quits.
sokudo::test::RunResult window_run(const TempDir& d, const std::string& archive, const std::string& args) {
  const std::string play = sokudo::test::driver_env(sokudo::test::suite_driver()) +
                           sokudo::test::shell_quote(sokudo::test::env_or("SOKUDO_PLAY", "sokudo-play"));
  const std::string script =
      "set -e; n=$((200 + $$ % 500)); Xvfb :$n -screen 0 320x240x24 -nolisten tcp >/dev/null 2>&1 & x=$!; "
      "trap 'kill $x' EXIT; export DISPLAY=:$n; for i in $(seq 50); do xdpyinfo >/dev/null 2>&1 && break; "
      "[ -e /tmp/.X11-unix/X$n ] && break; sleep 0.1; done; sleep 0.3; cd " +
      sokudo::test::shell_quote(d.path()) + "; " + play + " " + archive + " --size 200x200 " + args +
      " --quit-after 12 --screenshot-cmd 'import -window root -depth 8 PNG24:shot.png' > play.log 2>&1; cat play.log";
  return sokudo::test::run_command("bash -c " + sokudo::test::shell_quote(script));
}

bool have_xvfb() { return sokudo::test::run_command("command -v Xvfb && command -v import").exit_code == 0; }

}  // namespace

TEST(PlayerWindow, RendersIntoAWindowUnderXvfb) {
  ASSERT_TRUE(have_xvfb()) << "Xvfb or ImageMagick import missing: run scripts/setup";
  TempDir d;
  auto r = sokudo::test::run_python("player_images.py", {"volume", "smooth", "128", "64", "64", d.file("v.raw")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = sokudo::test::run_sokudo(
      {"volume", d.file("v.raw"), "--dims", "128,64,64", "--dtype", "u8", "-o", d.file("v.sok"), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = window_run(d, "v.sok", "--mode mip");
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  ASSERT_TRUE(sokudo::test::file_exists(d.file("shot.png"))) << r.out;
  r = sokudo::test::run_python("player_images.py", {"nonblank", d.file("shot.png")});
  EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
}

TEST(PlayerWindow, DrawsMeshletsIntoAWindowUnderXvfb) {
  ASSERT_TRUE(have_xvfb()) << "Xvfb or ImageMagick import missing: run scripts/setup";
  TempDir d;
  auto r = sokudo::test::run_python("mesh_scene.py", {"sphere", "0", "0", "0", "10", d.file("s.obj")});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = sokudo::test::run_sokudo({"mesh", d.file("s.obj"), "-o", d.file("m.sok"), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = window_run(d, "m.sok", "");
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  ASSERT_TRUE(sokudo::test::file_exists(d.file("shot.png"))) << r.out;
  r = sokudo::test::run_python("player_images.py", {"nonblank", d.file("shot.png")});
  EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
}
