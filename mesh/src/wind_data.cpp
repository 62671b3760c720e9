#include "treekit/mesh/wind_data.h"

#include <cmath>
#include <string>

#include <glm/geometric.hpp>
#include <glm/gtc/packing.hpp>

#include "treekit/mesh/gltf_builder.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/pose_rig.h"

namespace treekit {
namespace {

glm::vec3 texture_axes(glm::vec3 v, WindTextureSpace space) {
  return space == WindTextureSpace::Gltf ? gltf::to_y_up(v) : glm::vec3(v.x, -v.y, v.z);
}

}  // namespace

std::vector<WindElement> wind_elements(const Tree& tree, const WindDataOptions& options) {
  const PoseRig rig = make_pose_rig(tree);
  std::vector<WindElement> elements(rig.branches.size());
  for (const std::uint32_t bi : rig.order) {  // parents first: their level is known
    const BranchRig& b = rig.branches[bi];
    WindElement& e = elements[bi];
    e.pivot = rig.rest_cvs[b.first_cv].position;
    const glm::vec3 chord = b.rest_tip - e.pivot;
    const float chord_length = glm::length(chord);
    // A branch whose tip comes back to its base has no chord: its first segment leads.
    e.axis = chord_length > 1e-6f * b.length || b.cv_count < 2 ? chord / chord_length : rig.directions[b.first_cv + 1];
    e.length = b.length;
    e.parent = b.parent;
    e.level = b.parent < 0 ? 0 : elements[static_cast<std::size_t>(b.parent)].level + 1;
    e.flexibility = wind_flexibility(b, options.field.response, options.sample.placement.scale);
    const SwayPartial sway = main_sway(b, options.field, options.sample);
    e.frequency = sway.frequency;
    e.phase = sway.phase;
  }
  return elements;
}

std::vector<std::uint32_t> leaf_instance_elements(const Tree& tree, std::span<const LeafInstance> instances) {
  std::vector<std::uint32_t> out;
  out.reserve(instances.size());
  for (const LeafInstance& instance : instances) {
    const std::int32_t b = find_branch(tree, tree.leaves.at(instance.leaf).branch);
    if (b < 0) throw InvalidTree("leaf " + std::to_string(instance.leaf) + " is on a branch the tree does not have");
    out.push_back(static_cast<std::uint32_t>(b));
  }
  return out;
}

std::vector<std::uint32_t> merged_leaf_elements(std::span<const std::uint32_t> instance_elements,
                                                std::size_t prototype_vertices) {
  std::vector<std::uint32_t> out;
  out.reserve(instance_elements.size() * prototype_vertices);
  for (const std::uint32_t e : instance_elements) out.insert(out.end(), prototype_vertices, e);
  return out;
}

glm::ivec2 pivot_painter_size(std::size_t count) {
  int width = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(std::max<std::size_t>(count, 1)))));
  while (std::size_t(width) * std::size_t(width) < count) ++width;  // sqrt's rounding
  const int height = static_cast<int>((std::max<std::size_t>(count, 1) + std::size_t(width) - 1) / std::size_t(width));
  return {width, height};
}

glm::vec2 pivot_painter_uv(std::uint32_t element, glm::ivec2 size) {
  const std::uint32_t w = static_cast<std::uint32_t>(size.x);
  return {(float(element % w) + 0.5f) / float(size.x), (float(element / w) + 0.5f) / float(size.y)};
}

std::uint16_t pivot_painter_index_bits(std::uint32_t index) { return static_cast<std::uint16_t>(index + 1024u); }
std::uint32_t pivot_painter_index(std::uint16_t bits) { return std::uint32_t(bits) - 1024u; }

PivotPainterTextures pivot_painter_textures(std::span<const WindElement> elements, const PivotPainterOptions& options) {
  if (elements.size() > kMaxPivotPainterElements)
    throw InvalidParameter("Pivot Painter textures hold at most " + std::to_string(kMaxPivotPainterElements) +
                           " elements (the parent index is a half float); the tree has " +
                           std::to_string(elements.size()) + " branches");
  const glm::ivec2 size = pivot_painter_size(elements.size());
  const float scale = options.space == WindTextureSpace::Unreal ? 100.0f : 1.0f;
  PivotPainterTextures out;
  for (HalfImage* image : {&out.pivot_parent, &out.axis_extent}) {
    image->width = size.x;
    image->height = size.y;
    image->rgba.assign(4 * std::size_t(size.x) * std::size_t(size.y), 0);
  }
  const auto half = [](float v) { return glm::packHalf1x16(v); };
  for (std::size_t i = 0; i < elements.size(); ++i) {
    const WindElement& e = elements[i];
    const glm::vec3 pivot = scale * texture_axes(e.pivot, options.space);
    const glm::vec3 axis = texture_axes(e.axis, options.space);
    std::uint16_t* p = out.pivot_parent.rgba.data() + 4 * i;
    std::uint16_t* a = out.axis_extent.rgba.data() + 4 * i;
    for (int k = 0; k < 3; ++k) {
      p[k] = half(pivot[k]);
      a[k] = half(axis[k]);
    }
    p[3] =
        pivot_painter_index_bits(e.parent < 0 ? static_cast<std::uint32_t>(i) : static_cast<std::uint32_t>(e.parent));
    a[3] = half(scale * e.length);
  }
  return out;
}

}  // namespace treekit
