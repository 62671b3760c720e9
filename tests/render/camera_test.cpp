#include "treekit/render/camera.h"

#include <algorithm>
#include <array>
#include <cmath>

#include <gtest/gtest.h>
#include <glm/geometric.hpp>

#include "render_shapes.h"
#include "test_trees.h"
#include "treekit/tree/curve.h"
#include "treekit/tree/errors.h"

namespace treekit {
namespace {

using testing::project;

TEST(Camera, FramingFitsTheBoxTightlyInEveryView) {
  Box3 box;
  box.extend({-1.5f, -0.8f, 0.0f});
  box.extend({2.0f, 1.1f, 7.0f});
  for (View view : {View::Front, View::Side, View::Top, View::ThreeQuarter})
    for (Projection projection : {Projection::Perspective, Projection::Orthographic})
      for (float aspect : {0.6f, 1.0f, 1.8f}) {
        SCOPED_TRACE(::testing::Message() << view_name(view) << " aspect " << aspect << " ortho "
                                          << (projection == Projection::Orthographic));
        FramingOptions options;
        options.view = view;
        options.projection = projection;
        options.margin = 0.05f;
        const Camera cam = frame_box(box, aspect, options);
        float extent_x = 0.0f, extent_y = 0.0f, lo_x = 1e9f, hi_x = -1e9f, lo_y = 1e9f, hi_y = -1e9f;
        for (int i = 0; i < 8; ++i) {
          const glm::vec3 p((i & 1) ? box.max.x : box.min.x, (i & 2) ? box.max.y : box.min.y,
                            (i & 4) ? box.max.z : box.min.z);
          const glm::vec2 s = project(cam, aspect, p);
          extent_x = std::max(extent_x, std::abs(s.x));
          extent_y = std::max(extent_y, std::abs(s.y));
          lo_x = std::min(lo_x, s.x);
          hi_x = std::max(hi_x, s.x);
          lo_y = std::min(lo_y, s.y);
          hi_y = std::max(hi_y, s.y);
        }
        // Inside the margin, touching it on one axis, and centred.
        EXPECT_LE(extent_x, 0.9f + 1e-3f);
        EXPECT_LE(extent_y, 0.9f + 1e-3f);
        EXPECT_NEAR(std::max(extent_x, extent_y), 0.9f, 0.01f);
        EXPECT_NEAR(lo_x + hi_x, 0.0f, 0.01f);
        EXPECT_NEAR(lo_y + hi_y, 0.0f, 0.01f);
      }
}

TEST(Camera, ViewsLookWhereTheirNamesSay) {
  EXPECT_NEAR(glm::distance(view_direction(View::Front), glm::vec3(0, -1, 0)), 0.0f, 1e-6f);
  EXPECT_NEAR(glm::distance(view_direction(View::Side), glm::vec3(1, 0, 0)), 0.0f, 1e-6f);
  EXPECT_NEAR(glm::distance(view_direction(View::Top), glm::vec3(0, 0, 1)), 0.0f, 1e-6f);
  const glm::vec3 q = view_direction(View::ThreeQuarter);
  EXPECT_NEAR(q.x, -q.y, 1e-6f);
  EXPECT_NEAR(std::asin(q.z), glm::radians(20.0f), 1e-5f);
  // A turntable step turns the camera about +Z, counter-clockwise seen from above.
  const glm::vec3 turned = view_direction(View::Front, 90.0f);
  EXPECT_NEAR(glm::distance(turned, glm::vec3(1, 0, 0)), 0.0f, 1e-6f);
}

TEST(Camera, ParsesViewNames) {
  EXPECT_EQ(parse_view("front"), View::Front);
  EXPECT_EQ(parse_view("side"), View::Side);
  EXPECT_EQ(parse_view("top"), View::Top);
  EXPECT_EQ(parse_view("three-quarter"), View::ThreeQuarter);
  for (View v : {View::Front, View::Side, View::Top, View::ThreeQuarter}) EXPECT_EQ(parse_view(view_name(v)), v);
  try {
    parse_view("bottom");
    FAIL();
  } catch (const InvalidParameter& e) {
    EXPECT_NE(std::string(e.what()).find("bottom"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("three-quarter"), std::string::npos);
  }
}

TEST(Camera, JunctionCloseUpLooksAtWhereTheBranchLeavesItsParent) {
  const Tree tree = testing::make_test_tree();
  const Branch& child = tree.branches[3];
  const Camera cam = frame_junction(tree, child.id, 1.0f);
  const glm::vec3 junction = child.cvs.front().position;
  const glm::vec2 s = project(cam, 1.0f, junction);
  EXPECT_LT(std::abs(s.x), 0.3f);
  EXPECT_LT(std::abs(s.y), 0.3f);
  // Close: the frame is a few radii of the parent across, not the whole tree.
  const float parent_radius =
      evaluate(make_curve(tree.branches[static_cast<std::size_t>(child.parent)].cvs), child.parent_u).radius;
  const float frame_height =
      2.0f * glm::distance(cam.position, cam.target) * std::tan(glm::radians(0.5f * cam.vertical_fov_degrees));
  EXPECT_LT(frame_height, 12.0f * parent_radius);
  EXPECT_GT(frame_height, 2.0f * parent_radius);
  // Looking across the plane of the two branches.
  const glm::vec3 f = glm::normalize(cam.target - cam.position);
  const glm::vec3 child_dir = glm::normalize(child.cvs.back().position - child.cvs.front().position);
  EXPECT_LT(std::abs(glm::dot(f, child_dir)), 0.5f);
  EXPECT_GT(cam.near_clip, 0.0f);
  EXPECT_LT(cam.near_clip, glm::distance(cam.position, junction));
}

TEST(Camera, JunctionCloseUpRefusesTrunksAndUnknownIds) {
  const Tree tree = testing::make_test_tree();
  EXPECT_THROW(frame_junction(tree, 0, 1.0f), InvalidParameter);
  try {
    frame_junction(tree, 999, 1.0f);
    FAIL();
  } catch (const InvalidParameter& e) {
    EXPECT_NE(std::string(e.what()).find("999"), std::string::npos);
  }
}

}  // namespace
}  // namespace treekit
