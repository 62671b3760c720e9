#pragma once
// Mesh files: OBJ and PLY (read and write), GLB (write).
//
// Readers keep the vertices shared (no welding, no splitting), fan-triangulate polygons,
// and throw FileError("<file>:<line>: <problem>") for anything they cannot trust:
// missing or out-of-range indices, non-numeric or non-finite values, truncated binary
// data, unknown PLY formats. OBJ normals and UVs are indexed per corner; a vertex takes
// those of its first corner. PLY: ascii, binary_little_endian and binary_big_endian;
// vertex properties x y z [nx ny nz] [s t | u v | texture_u texture_v] of any scalar
// type; faces as a list property vertex_indices or vertex_index, and a texcoord list (u v
// per corner, as MeshLab writes it); other elements skipped. Corner UVs (OBJ's vt per
// corner, PLY's texcoord) become Mesh::corner_uvs only where the vertex UVs cannot give
// them, so a hero whose bark charts meet at seams keeps its vertices shared, while a tube
// file, whose corners differ only by the writers' seam and pole rules, reads as it always
// has (vertex UVs alone).
//
// Axes. treekit works in metres, Z up. OBJ's convention is Y up, so OBJ files are written
// Y up by default ((x, y, z) -> (x, z, -y)) and say so in their first line; a reader
// converts back: an OBJ whose first line is treekit's "... Z up ..." is read as it is, any
// other OBJ as Y up (MeshReadOptions::obj_up overrides both). PLY has no convention and
// stays in treekit's axes; GLB is always Y up (glTF's rule).
//
// Leaves. Leaf cards are open surfaces by design, so a file keeps them apart from the bark:
// OBJ as the object "leaves" with the material "leaves", GLB as the mesh, node and material
// "leaves", PLY as faces whose property `leaf` is 1, written after the bark's (other readers
// skip the property). read_mesh_parts() tells the two apart again: OBJ triangles under an
// object, group or material named "leaves" or "leaf" (any case), PLY faces with leaf ≠ 0.
//
// Writers are atomic (temporary file, then rename). A mesh's corner_uvs are written as
// they are, without the seam and pole rules below, so they come back on reading (OBJ: the
// corners index them; PLY: the faces' texcoord, and each vertex's s t its first corner's
// when the mesh has no vertex UVs; GLB: split per corner); a list that is not three a
// triangle is a bug (std::logic_error). OBJ keeps positions shared and gives
// corners their own texture coordinates across a UV seam (the tube seam at u = 0) and
// their own normals where the vertex normal cannot serve the face (split_for_render), so
// the file stays watertight. It is written compactly: each connected piece (a tube, a leaf)
// writes its vertices and normals and then its faces, which name them by relative indices;
// the texture coordinates are one pool at the top (each value once, the most used first, so
// merged leaves share their prototype's few); a piece writes each distinct normal once (a
// flat leaf one); two triangles that make a flat convex quad are one face whose fan from its
// first corner gives them back; numbers are as short as MeshWriteOptions::obj_precision
// allows. PLY is binary little-endian with float x y z nx ny nz s t per
// vertex plus each face's corner UVs as a `texcoord` list (continuous across the seam, read
// by MeshLab and Blender), and, when the scene has them, the vertex holders (mesh.h) as a
// vertex property `int branch` and an element `hero_branch` (`uint id`) that other readers
// skip; GLB converts Z-up to glTF's Y-up, splits vertices where UVs or
// normals must differ per corner, writes bark and leaf materials, and carries leaf
// instances with EXT_mesh_gpu_instancing.

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include <glm/vec3.hpp>

#include "treekit/mesh/leaves.h"
#include "treekit/mesh/mesh.h"
#include "treekit/mesh/wind_data.h"

namespace treekit {

enum class MeshFormat { Obj, Ply, Glb };
// By extension (case-insensitive); throws FileError naming the path for anything else.
MeshFormat mesh_format(const std::filesystem::path& path);

// The axes an OBJ file is written in or read from.
enum class ObjUp { Auto, Y, Z };

struct MeshWriteOptions {
  bool normals = true;      // write normals when the mesh has them
  bool uvs = true;          // write UVs when the mesh has them
  ObjUp obj_up = ObjUp::Y;  // OBJ only: Y (the format's convention; Auto means Y) or Z (treekit's axes)
  // OBJ only: the largest distance, metres, from a written vertex to its position. Each
  // coordinate gets the fewest decimals that keep it (more in a piece where rounding would
  // turn a triangle over), normals 3 and UVs 4. 0: every number in its shortest exact form.
  float obj_precision = 0.0f;
  // OBJ only: faces name their piece's vertices and normals by negative indices (-1 the last
  // written), as the format allows; false: absolute indices, for readers that need them.
  bool obj_relative_indices = true;
  // What the file holds, for the OBJ and PLY header comment (e.g. "tube mesh", "hero mesh").
  std::string description = "mesh";
};

struct MeshReadOptions {
  // OBJ only: Auto reads treekit's own Z-up files as they are and every other OBJ as Y up.
  ObjUp obj_up = ObjUp::Auto;
};

// A tree's geometry for export: bark, leaves merged into one mesh, and/or leaves as
// instances of one prototype (in prototype space, see leaves.h).
struct MeshScene {
  Mesh bark;
  std::vector<std::uint32_t> bark_uv_poles;  // bark vertices with no angle around (TubeMesh::poles)
  VertexHolders bark_holders;                // empty, or one per bark vertex (written to PLY)
  // Per bark triangle, nonzero where it is flat-shaded in OBJ and GLB (Arbaro's Smooth:
  // faceted_triangles in tubes.h); empty: smooth everywhere. PLY keeps vertex normals.
  std::vector<char> bark_faceted;
  // Leaves merged, as instances of a prototype, or both (GLB: see LeafLayout).
  Mesh merged_leaves;
  Mesh leaf_prototype;
  std::vector<LeafInstance> leaf_instances;
  // Shader-wind data (wind_data.h), GLB only: with elements, per bark vertex, per merged-leaf
  // vertex and per leaf instance its element (each list empty only where the scene has none).
  WindVertexData wind;
  glm::vec3 bark_color{0.36f, 0.27f, 0.20f};  // sRGB
  glm::vec3 leaf_color{0.26f, 0.45f, 0.16f};  // sRGB
};

// How a GLB holds the leaves. Both: merged geometry in the default scene ("leaves merged"),
// which every importer shows, and the instances (EXT_mesh_gpu_instancing, used, not
// required) in a second scene ("leaves instanced") for an engine that asks for it; Instanced:
// the instances only (small, but an importer without the extension shows one leaf); Merged:
// the geometry only. OBJ and PLY always merge them.
enum class LeafLayout { Both, Instanced, Merged };
// "both", "instanced", "merged"; leaf_layout_from_name throws InvalidParameter for others.
const char* leaf_layout_name(LeafLayout layout);
LeafLayout leaf_layout_from_name(std::string_view name);
// Puts the leaves into `scene` as `layout` asks for a file of `format` (merged but for GLB).
void set_scene_leaves(MeshScene& scene, Mesh prototype, std::vector<LeafInstance> instances, LeafLayout layout,
                      MeshFormat format);

// OBJ or PLY by extension, in treekit's axes: every triangle of the file, bark and leaves.
Mesh read_mesh(const std::filesystem::path& path, const MeshReadOptions& options = {});
Mesh read_obj(const std::filesystem::path& path, const MeshReadOptions& options = {});
Mesh read_ply(const std::filesystem::path& path);
// OBJ or PLY by extension, leaves apart from bark (see "Leaves" above); each part keeps only
// the vertices its triangles use.
MeshParts read_mesh_parts(const std::filesystem::path& path, const MeshReadOptions& options = {});

// OBJ, PLY or GLB by extension.
void write_mesh(const std::filesystem::path& path, const Mesh& bark, const MeshWriteOptions& options = {});
// OBJ gets the instances expanded into geometry after the merged leaves, as separate objects
// "bark" and "leaves" with materials in a sibling .mtl file; PLY gets them after the bark,
// their faces marked `leaf` (their holders, when the bark has them, are VertexHolders::kLeaf).
void write_scene(const std::filesystem::path& path, const MeshScene& scene, const MeshWriteOptions& options = {});

// The individual writers, for callers that already know the format.
void write_obj(const std::filesystem::path& path, const MeshScene& scene, const MeshWriteOptions& options = {});
void write_ply(const std::filesystem::path& path, const Mesh& mesh, const MeshWriteOptions& options = {});
void write_glb(const std::filesystem::path& path, const MeshScene& scene, const MeshWriteOptions& options = {});

// The GLB bytes write_glb writes.
std::vector<std::byte> encode_glb(const MeshScene& scene, const MeshWriteOptions& options = {});

// A render mesh: vertices duplicated where a corner needs its own UV or normal.
//  - A mesh's corner_uvs are taken as they are: a vertex is split into one per distinct UV
//    of its corners, and the result has per-vertex UVs and no corner UVs (what a GPU
//    format holds). Otherwise vertex UVs interpolate continuously: corners of triangles
//    that span the u = 0 seam get u + 1, and each pole (a vertex with no angle around,
//    e.g. a cap centre) gets, per triangle, the mean u of the triangle's other corners.
//  - A corner whose vertex normal is missing, zero or more than 70 degrees off its face
//    (the apex of a tip cone: its normal along the axis is nearly perpendicular to every
//    face around it) gets the normalised mean of the triangle's other two vertex normals,
//    or the face normal where those do not serve either.
// Vertices no triangle uses are dropped. Positions become duplicated (no longer watertight
// by index); `source[v]` is the input vertex that output vertex v copies.
struct RenderMesh {
  Mesh mesh;
  std::vector<std::uint32_t> source;
};
// `faceted`: per triangle, nonzero for flat shading (every corner takes the face's normal).
RenderMesh split_for_render(const Mesh& mesh, const std::vector<std::uint32_t>& poles = {},
                            const std::vector<char>& faceted = {});

}  // namespace treekit
