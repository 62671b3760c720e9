#pragma once
// Cameras and automatic framing. World is Z-up; "front" looks along +Y (the camera stands
// on the −Y side), "side" looks along −X, "top" looks down −Z with +Y up in the image, and
// "three-quarter" stands front-right, 45° round and 20° up. Framing fits the eight corners
// of a box exactly into the image (with a margin), so tall trees fill a portrait image and
// wide ones a landscape image.

#include <cstdint>
#include <string_view>

#include <glm/vec3.hpp>

#include "treekit/render/render_scene.h"
#include "treekit/tree/tree.h"

namespace treekit {

enum class Projection : std::uint8_t { Perspective, Orthographic };

struct Camera {
  glm::vec3 position{0.0f, -10.0f, 2.0f};
  glm::vec3 target{0.0f, 0.0f, 2.0f};
  glm::vec3 up{0.0f, 0.0f, 1.0f};  // need not be perpendicular to the view direction
  Projection projection = Projection::Perspective;
  float vertical_fov_degrees = 30.0f;  // perspective
  float ortho_height = 10.0f;          // orthographic: world height the image spans
  // Geometry nearer than this (along the view axis) is cut away, so a close-up can look
  // through the foliage in front of it.
  float near_clip = 0.0f;
};

enum class View : std::uint8_t { Front, Side, Top, ThreeQuarter };

// "front", "side", "top", "three-quarter"; throws InvalidParameter naming the known views.
View parse_view(std::string_view name);
std::string_view view_name(View view);

struct FramingOptions {
  View view = View::ThreeQuarter;
  // Turn of the camera about the vertical axis through the box centre, counter-clockwise
  // seen from above (turntables step this).
  float azimuth_degrees = 0.0f;
  Projection projection = Projection::Perspective;
  float vertical_fov_degrees = 30.0f;
  float margin = 0.05f;  // fraction of the image height kept free at each border
};

// Unit vector from the framed point towards the camera for `view` turned by `azimuth`.
glm::vec3 view_direction(View view, float azimuth_degrees = 0.0f);

// The camera for `view` that fits `box` into an image of width / height `aspect`.
// Precondition: box not empty.
Camera frame_box(const Box3& box, float aspect, const FramingOptions& options = {});

// A box holding everything `box` sweeps turning about the vertical axis through its
// centre. Frame it once, then orbit() that camera: every turntable frame has one scale.
Box3 turntable_bounds(const Box3& box);

// `camera` turned by `degrees` about the vertical axis through `pivot` (counter-clockwise
// seen from above).
Camera orbit(const Camera& camera, glm::vec3 pivot, float degrees);

struct JunctionFramingOptions {
  float vertical_fov_degrees = 30.0f;
  // Image height, in radii of the thicker of the two branches at the junction.
  float extent_in_radii = 7.0f;
};

// A close-up of the junction where branch `branch_id` leaves its parent: looking across
// the plane of the two tangents (from the three-quarter side), parent axis upright in the
// image, with geometry in front of the junction clipped away. Throws InvalidParameter when
// there is no such branch or it is a trunk.
Camera frame_junction(const Tree& tree, std::uint32_t branch_id, float aspect,
                      const JunctionFramingOptions& options = {});

}  // namespace treekit
