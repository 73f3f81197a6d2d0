// file_stem: the object name the CLI gives an input (tools/cmd_volume.cpp, tools/mesh_converter.cpp).
#include <gtest/gtest.h>

#include <string>

#include "formats/archive/file_name.h"

using sokudo::file_stem;

TEST(FileStem, DropsTheDirectoryAndOneExtensionOrACompressedPair) {
  EXPECT_EQ(file_stem("/data/scan.h5", "volume"), "scan");
  EXPECT_EQ(file_stem("brain.nii.gz", "volume"), "brain");
  EXPECT_EQ(file_stem("a/b/dragon.ply.gz", "mesh"), "dragon");
  EXPECT_EQ(file_stem("part.obj.gz", "mesh"), "part");
  EXPECT_EQ(file_stem("gear.stl.gz", "mesh"), "gear");
  EXPECT_EQ(file_stem("stack.tar.gz", "volume"), "stack.tar");  // not a compressed input pair
  EXPECT_EQ(file_stem("series.v2.tif", "volume"), "series.v2");
  EXPECT_EQ(file_stem("noext", "volume"), "noext");
  EXPECT_EQ(file_stem("dir/.hidden", "volume"), ".hidden");  // a leading dot is not an extension
}

TEST(FileStem, FallsBackWhenNothingIsLeftAndFitsTheArchiveNameField) {
  EXPECT_EQ(file_stem("", "volume"), "volume");
  EXPECT_EQ(file_stem("dir/", "mesh"), "mesh");
  EXPECT_EQ(file_stem(".nii.gz", "volume"), ".nii");  // ".nii.gz" alone: only ".gz" comes off
  EXPECT_EQ(file_stem(std::string(100, 'x') + ".raw", "volume"), std::string(63, 'x'));
}
