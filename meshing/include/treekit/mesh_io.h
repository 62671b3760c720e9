#pragma once
// Mesh files: OBJ and PLY (read and write), GLB (write, through tinygltf).
//
// Readers keep the vertices shared (no welding, no splitting), fan-triangulate polygons,
// and throw FileError("<file>:<line>: <problem>") for anything they cannot trust:
// missing or out-of-range indices, non-numeric or non-finite values, truncated binary
// data, unknown PLY formats. OBJ normals and UVs are indexed per corner; a vertex takes
// those of its first corner. PLY: ascii, binary_little_endian and binary_big_endian;
// vertex properties x y z [nx ny nz] [s t | u v | texture_u texture_v] of any scalar
// type; faces as a list property vertex_indices or vertex_index; other elements skipped.
//
// Writers are atomic (temporary file, then rename). OBJ keeps positions shared and gives
// corners across a UV seam (the tube seam at u = 0) their own texture coordinates, so
// the file stays watertight; PLY is binary little-endian with float x y z nx ny nz s t;
// GLB converts Z-up to glTF's Y-up, splits UV seams, writes bark and leaf materials, and
// carries leaf instances with EXT_mesh_gpu_instancing.

#include <filesystem>
#include <vector>

#include <glm/vec3.hpp>

#include "treekit/leaves.h"
#include "treekit/mesh.h"

namespace treekit {

enum class MeshFormat { Obj, Ply, Glb };
// By extension (case-insensitive); throws FileError naming the path for anything else.
MeshFormat mesh_format(const std::filesystem::path& path);

struct MeshWriteOptions {
  bool normals = true;  // write normals when the mesh has them
  bool uvs = true;      // write UVs when the mesh has them
};

// A tree's geometry for export: bark, leaves merged into one mesh, and/or leaves as
// instances of one prototype (in prototype space, see leaves.h).
struct MeshScene {
  Mesh bark;
  std::vector<std::uint32_t> bark_uv_poles;  // bark vertices with no angle around (TubeMesh::poles)
  Mesh merged_leaves;
  Mesh leaf_prototype;
  std::vector<LeafInstance> leaf_instances;
  glm::vec3 bark_color{0.36f, 0.27f, 0.20f};  // sRGB
  glm::vec3 leaf_color{0.26f, 0.45f, 0.16f};  // sRGB
};

// OBJ or PLY by extension.
Mesh read_mesh(const std::filesystem::path& path);
Mesh read_obj(const std::filesystem::path& path);
Mesh read_ply(const std::filesystem::path& path);

// OBJ, PLY or GLB by extension.
void write_mesh(const std::filesystem::path& path, const Mesh& bark, const MeshWriteOptions& options = {});
// OBJ and PLY get the instances expanded into geometry after the merged leaves (OBJ as
// separate objects "bark" and "leaves" with materials in a sibling .mtl file).
void write_scene(const std::filesystem::path& path, const MeshScene& scene, const MeshWriteOptions& options = {});

// The individual writers, for callers that already know the format.
void write_obj(const std::filesystem::path& path, const MeshScene& scene, const MeshWriteOptions& options = {});
void write_ply(const std::filesystem::path& path, const Mesh& mesh, const MeshWriteOptions& options = {});
void write_glb(const std::filesystem::path& path, const MeshScene& scene, const MeshWriteOptions& options = {});

// The GLB bytes write_glb writes.
std::vector<std::byte> encode_glb(const MeshScene& scene, const MeshWriteOptions& options = {});

// Duplicates vertices so that UVs interpolate continuously: corners of triangles that span
// the u = 0 seam get u + 1, and each pole (a vertex with no angle around, e.g. a cap
// centre) gets, per triangle, the mean u of the triangle's other corners. Positions
// become duplicated (a render mesh, no longer watertight by index).
Mesh split_uv_seams(const Mesh& mesh, const std::vector<std::uint32_t>& poles = {});

}  // namespace treekit
