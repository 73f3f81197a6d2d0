// weld_vertices (tools/vertex_welder.cpp) against a brute-force reading of its contract: with
// tolerance 0 a vertex welds onto the first earlier vertex with equal coordinates (-0 == +0);
// with tolerance T it welds onto the first earlier representative within T on every axis, and
// representatives never merge. In process, no CLI.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "tools/vertex_welder.h"

namespace sokudo {
namespace {

// The contract, O(n^2): remap (absolute indices) and the merged count.
uint64_t brute_force(const std::vector<float>& p, uint64_t begin, uint64_t end, double tol,
                     std::vector<uint32_t>& remap) {
  remap.assign(end - begin, 0);
  std::vector<uint64_t> reps;
  uint64_t merged = 0;
  for (uint64_t v = begin; v < end; ++v) {
    int64_t onto = -1;
    for (uint64_t r : reps) {
      bool near = true;
      for (int a = 0; a < 3; ++a) {
        const double d = std::abs(double(p[3 * v + a]) - double(p[3 * r + a]));
        near = near && (tol == 0 ? p[3 * v + a] == p[3 * r + a] : d <= tol);
      }
      if (near) {
        onto = int64_t(r);
        break;
      }
    }
    if (onto < 0)
      reps.push_back(v), remap[v - begin] = uint32_t(v);
    else
      remap[v - begin] = uint32_t(onto), ++merged;
  }
  return merged;
}

// Corners of a jittered lattice: many exact repeats, -0/+0 pairs, near misses within and just
// outside a tolerance.
std::vector<float> corners(size_t n, uint32_t seed, float jitter) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> cell(-3, 3);
  std::uniform_real_distribution<float> j(-jitter, jitter);
  std::vector<float> p;
  for (size_t i = 0; i < n; ++i)
    for (int a = 0; a < 3; ++a) {
      const int c = cell(rng);
      float x = float(c) * 0.5f + (jitter > 0 ? j(rng) : 0.f);
      if (c == 0 && rng() % 2) x = -0.f;
      p.push_back(x);
    }
  return p;
}

TEST(VertexWelder, ExactWeldMatchesTheContractIncludingSignedZeros) {
  const auto p = corners(3000, 1, 0);
  for (uint64_t begin : {uint64_t(0), uint64_t(517)}) {
    const uint64_t end = 3000;
    std::vector<uint32_t> got(end - begin), want;
    const uint64_t merged = weld_vertices(p, begin, end, 0, got.data());
    EXPECT_EQ(merged, brute_force(p, begin, end, 0, want));
    EXPECT_EQ(got, want);
    EXPECT_GT(merged, 2000u);  // 343 distinct corners: most vertices weld
  }
}

TEST(VertexWelder, ToleranceWeldMatchesTheContractAndMovesNoVertexFurtherThanT) {
  for (double tol : {0.01, 0.05, 0.2}) {
    const auto p = corners(2000, 2, 0.06f);
    std::vector<uint32_t> got(2000), want;
    const uint64_t merged = weld_vertices(p, 0, 2000, tol, got.data());
    EXPECT_EQ(merged, brute_force(p, 0, 2000, tol, want)) << "tolerance " << tol;
    EXPECT_EQ(got, want) << "tolerance " << tol;
    for (size_t v = 0; v < got.size(); ++v)
      for (int a = 0; a < 3; ++a) ASSERT_LE(std::abs(p[3 * v + a] - p[3 * got[v] + a]), tol + 1e-7) << v;
    EXPECT_GT(merged, 0u);
    EXPECT_LT(merged, 2000u);
  }
}

}  // namespace
}  // namespace sokudo
