// The plain mesh's helpers.

#include "treekit/mesh/mesh.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <vector>

namespace treekit {
namespace {

TEST(VertexTriangles, EachVertexListsTheTrianglesRoundItInIndexOrder) {
  // A fan of four triangles round vertex 0, a vertex no triangle uses (5), and a degenerate
  // triangle that names vertex 2 twice.
  Mesh mesh;
  mesh.positions.resize(7, glm::vec3(0.0f));
  mesh.triangles = {{0, 1, 2}, {0, 2, 3}, {0, 3, 4}, {0, 4, 1}, {2, 6, 2}};
  const VertexTriangles round = vertex_triangles(mesh);
  ASSERT_EQ(round.offsets.size(), mesh.positions.size() + 1);
  EXPECT_EQ(round.triangles.size(), 3 * mesh.triangles.size());
  const auto of = [&](std::uint32_t v) {
    return std::vector<std::uint32_t>(round.triangles.begin() + round.offsets[v],
                                      round.triangles.begin() + round.offsets[v + 1]);
  };
  EXPECT_EQ(of(0), (std::vector<std::uint32_t>{0, 1, 2, 3}));
  EXPECT_EQ(of(1), (std::vector<std::uint32_t>{0, 3}));
  EXPECT_EQ(of(2), (std::vector<std::uint32_t>{0, 1, 4, 4}));
  EXPECT_EQ(of(4), (std::vector<std::uint32_t>{2, 3}));
  EXPECT_TRUE(of(5).empty());
  EXPECT_EQ(of(6), (std::vector<std::uint32_t>{4}));
  // Against the definition, for every vertex.
  for (std::uint32_t v = 0; v < mesh.positions.size(); ++v) {
    std::vector<std::uint32_t> expected;
    for (std::uint32_t t = 0; t < mesh.triangles.size(); ++t)
      for (int c = 0; c < 3; ++c)
        if (mesh.triangles[t][c] == v) expected.push_back(t);
    EXPECT_EQ(of(v), expected) << "vertex " << v;
  }
}

}  // namespace
}  // namespace treekit
