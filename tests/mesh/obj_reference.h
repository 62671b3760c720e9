#pragma once
// OBJ files as an independent reader (tinyobjloader) sees them, so tests check what other
// importers build from treekit's files, not only what treekit's own reader builds.

#include <array>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include <tiny_obj_loader.h>
#include <glm/vec2.hpp>
#include <glm/vec3.hpp>

namespace treekit::testing {

struct ReferenceObj {
  struct Corner {
    int v = -1, vt = -1, vn = -1;  // 0-based into the arrays below; -1: none given
  };
  struct Face {
    std::string object;
    std::vector<Corner> corners;
  };
  std::vector<glm::vec3> positions, normals;  // in the file's axes
  std::vector<glm::vec2> uvs;
  std::vector<Face> faces;  // in file order

  // Each face fanned from its first corner, as most importers triangulate, in file order.
  std::vector<std::array<Corner, 3>> fan_triangles() const {
    std::vector<std::array<Corner, 3>> out;
    for (const Face& f : faces)
      for (std::size_t k = 1; k + 1 < f.corners.size(); ++k)
        out.push_back({f.corners[0], f.corners[k], f.corners[k + 1]});
    return out;
  }
};

inline ReferenceObj read_reference_obj(const std::filesystem::path& path) {
  tinyobj::ObjReaderConfig config;
  config.triangulate = false;
  config.mtl_search_path = path.parent_path().string();
  tinyobj::ObjReader reader;
  if (!reader.ParseFromFile(path.string(), config))
    throw std::runtime_error(path.string() + ": tinyobjloader: " + reader.Error());
  const tinyobj::attrib_t& a = reader.GetAttrib();
  ReferenceObj obj;
  for (std::size_t i = 0; i + 2 < a.vertices.size(); i += 3)
    obj.positions.emplace_back(a.vertices[i], a.vertices[i + 1], a.vertices[i + 2]);
  for (std::size_t i = 0; i + 2 < a.normals.size(); i += 3)
    obj.normals.emplace_back(a.normals[i], a.normals[i + 1], a.normals[i + 2]);
  for (std::size_t i = 0; i + 1 < a.texcoords.size(); i += 2) obj.uvs.emplace_back(a.texcoords[i], a.texcoords[i + 1]);
  // tinyobjloader groups faces by shape; treekit writes each object's faces together, so
  // shape order is file order.
  for (const tinyobj::shape_t& shape : reader.GetShapes()) {
    std::size_t index = 0;
    for (const unsigned char n : shape.mesh.num_face_vertices) {
      ReferenceObj::Face face{.object = shape.name, .corners = {}};
      for (unsigned char k = 0; k < n; ++k, ++index) {
        const tinyobj::index_t& i = shape.mesh.indices[index];
        face.corners.push_back({i.vertex_index, i.texcoord_index, i.normal_index});
      }
      obj.faces.push_back(std::move(face));
    }
  }
  return obj;
}

}  // namespace treekit::testing
