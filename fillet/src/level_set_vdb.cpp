// Everything that touches OpenVDB: the narrow band as a FloatGrid, its surface, its file.

#include <algorithm>
#include <cmath>

#include <openvdb/openvdb.h>
#include <openvdb/tools/SignedFloodFill.h>
#include <openvdb/tools/VolumeToMesh.h>
#include <glm/geometric.hpp>

#include "treekit/fillet/hero_mesh.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/file_util.h"

namespace treekit {
namespace {

void initialize_vdb() {
  static const bool done = [] {
    openvdb::initialize();
    return true;
  }();
  (void)done;
}

openvdb::FloatGrid::Ptr to_grid(const SparseDistanceField& field, const Progress* progress = nullptr) {
  initialize_vdb();
  auto grid = openvdb::FloatGrid::create(field.band);
  grid->setTransform(openvdb::math::Transform::createLinearTransform(double(field.voxel)));
  grid->setGridClass(openvdb::GRID_LEVEL_SET);
  grid->setName("hero");
  auto& tree = grid->tree();
  for (std::size_t b = 0; b < field.bricks.size(); ++b) {
    if (b % 4096 == 0) throw_if_cancelled(progress);
    const glm::ivec3 o = field.brick_origins[b];
    auto* leaf = tree.touchLeaf(openvdb::Coord(o.x, o.y, o.z));
    const auto& values = field.bricks[b];
    // OpenVDB's leaf layout is x-major too: offset = (x << 6) | (y << 3) | z.
    for (openvdb::Index i = 0; i < 512; ++i) {
      // A sample exactly on the surface (a trunk's flat base on a grid plane) is moved a
      // ten-thousandth of a voxel outside: volumeToMesh would put vertices on the sample,
      // and the triangles round it collapse.
      const float v = values[i] == 0.0f ? 1e-4f * field.voxel : values[i];
      if (std::abs(v) < field.band)
        leaf->setValueOn(i, v);
      else
        leaf->setValueOff(i, v < 0.0f ? -field.band : field.band);
    }
  }
  throw_if_cancelled(progress);
  openvdb::tools::signedFloodFill(tree);
  return grid;
}

}  // namespace

Mesh extract_surface(const SparseDistanceField& field, const Progress* progress) {
  report_progress(progress, "extract", 0.0);
  const auto grid = to_grid(field, progress);
  throw_if_cancelled(progress);
  std::vector<openvdb::Vec3s> points;
  std::vector<openvdb::Vec3I> triangles;
  std::vector<openvdb::Vec4I> quads;
  openvdb::tools::volumeToMesh(*grid, points, triangles, quads, 0.0, 0.0);
  throw_if_cancelled(progress);
  Mesh mesh;
  mesh.positions.resize(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) mesh.positions[i] = {points[i].x(), points[i].y(), points[i].z()};
  mesh.triangles.reserve(triangles.size() + 2 * quads.size());
  // volumeToMesh winds its faces clockwise seen from outside: reverse every one.
  for (const auto& t : triangles) mesh.triangles.emplace_back(t[0], t[2], t[1]);
  for (const auto& q : quads) {
    const glm::vec3 &a = mesh.positions[q[0]], &b = mesh.positions[q[1]], &c = mesh.positions[q[2]],
                    &d = mesh.positions[q[3]];
    if (glm::dot(a - c, a - c) <= glm::dot(b - d, b - d)) {
      mesh.triangles.emplace_back(q[0], q[2], q[1]);
      mesh.triangles.emplace_back(q[0], q[3], q[2]);
    } else {
      mesh.triangles.emplace_back(q[1], q[3], q[2]);
      mesh.triangles.emplace_back(q[1], q[0], q[3]);
    }
  }
  report_progress(progress, "extract", 1.0);
  return mesh;
}

void write_level_set(const SparseDistanceField& field, const std::filesystem::path& path) {
  const auto grid = to_grid(field);
  AtomicOutput out(path);
  try {
    openvdb::io::File file(out.temp_path().string());
    file.write({grid});
    file.close();
  } catch (const openvdb::Exception& e) {
    throw FileError(path.string() + ": cannot write the level set: " + e.what());
  }
  out.commit();
}

}  // namespace treekit
