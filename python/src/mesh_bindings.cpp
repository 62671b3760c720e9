// treekit::mesh: meshes as NumPy views, tube meshes, leaves, mesh files.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include <pybind11/operators.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include "common.h"
#include "treekit/mesh/leaves.h"
#include "treekit/mesh/mesh.h"
#include "treekit/mesh/mesh_io.h"
#include "treekit/mesh/tubes.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/file_util.h"
#include "treekit/tree/tree.h"

namespace treekit::python {
namespace {

static_assert(sizeof(glm::vec3) == 3 * sizeof(float) && sizeof(glm::vec2) == 2 * sizeof(float));
static_assert(sizeof(glm::uvec3) == 3 * sizeof(std::uint32_t));
static_assert(sizeof(glm::quat) == 4 * sizeof(float));

using Color = std::tuple<float, float, float>;

glm::vec3 to_vec3(const Color& c) { return {std::get<0>(c), std::get<1>(c), std::get<2>(c)}; }
py::tuple color_tuple(glm::vec3 v) { return py::make_tuple(v.x, v.y, v.z); }

ObjUp parse_up(const std::string& up, bool reading, const char* function) {
  if (reading && up == "auto") return ObjUp::Auto;
  if (up == "y" || up == "Y") return ObjUp::Y;
  if (up == "z" || up == "Z") return ObjUp::Z;
  throw InvalidParameter(std::string(function) + ": up: expected " + (reading ? "'auto', 'y' or 'z'" : "'y' or 'z'") +
                         ", got '" + printable(up, 40) + "'");
}

// Views of a Mesh's vectors, with `owner` (the Python Mesh) as their base.
py::object positions_view(py::handle owner, const Mesh& m) {
  return rows_view<float>(owner, m.positions.data(), m.positions.size(), 3, sizeof(glm::vec3));
}
py::object triangles_view(py::handle owner, const Mesh& m) {
  return rows_view<std::uint32_t>(owner, m.triangles.data(), m.triangles.size(), 3, sizeof(glm::uvec3));
}
py::object normals_view(py::handle owner, const Mesh& m) {
  if (m.normals.empty()) return py::none();
  return rows_view<float>(owner, m.normals.data(), m.normals.size(), 3, sizeof(glm::vec3));
}
py::object uvs_view(py::handle owner, const Mesh& m) {
  if (m.uvs.empty()) return py::none();
  return rows_view<float>(owner, m.uvs.data(), m.uvs.size(), 2, sizeof(glm::vec2));
}

// The materials file treekit's OBJ writer puts beside `obj` (x.obj: x.mtl).
std::filesystem::path obj_materials_path(const std::filesystem::path& obj) {
  std::filesystem::path mtl = obj;
  mtl.replace_extension(".mtl");
  return mtl;
}

// As the command line does: an OBJ never replaces a .mtl that treekit did not write.
void refuse_foreign_materials(const std::filesystem::path& obj) {
  const std::filesystem::path mtl = obj_materials_path(obj);
  std::error_code ec;
  if (!std::filesystem::exists(mtl, ec)) return;
  std::ifstream in(mtl);
  std::string first;
  std::getline(in, first);
  if (first.rfind("# treekit materials", 0) != 0)
    throw InvalidParameter("write_mesh: " + mtl.string() +
                           ": not written by treekit (its first line is not \"# treekit materials\"); writing " +
                           obj.filename().string() + " would replace it");
}

std::shared_ptr<LeavesObject> make_leaves(const Tree& tree, const py::object& shape, int max_level, bool merged,
                                          const std::string& glb) {
  auto out = std::make_shared<LeavesObject>();
  LeafPrototypeOptions prototype;
  prototype.aspect = tree.style.leaf_aspect;
  if (shape.is_none()) {
    const LeafShape s = tree.style.leaf_shape == LeafShape::Custom ? LeafShape::Blade : tree.style.leaf_shape;
    out->prototype = make_leaf_prototype(s, prototype);
  } else if (py::isinstance<py::str>(shape) && shape.cast<std::string>() == "quad") {
    out->prototype = make_quad_leaf(prototype);
  } else if (py::isinstance<py::str>(shape) && shape.cast<std::string>() == "blade") {
    out->prototype = make_blade_leaf(prototype);
  } else if (py::isinstance<Mesh>(shape)) {
    out->prototype = shape.cast<const Mesh&>();
  } else {
    out->prototype = read_leaf_prototype(to_path(shape, "leaves: shape"));
  }
  LeafInstanceOptions options;
  options.max_level = max_level;
  out->instances = leaf_instances(tree, options);
  out->glb = merged ? LeafLayout::Merged : leaf_layout_from_name(glb);
  out->leaf_color = tree.style.leaf_color;
  return out;
}

}  // namespace

void init_mesh(py::module_& m) {
  // ---- Mesh ---------------------------------------------------------------------------------
  py::class_<Mesh, std::shared_ptr<Mesh>>(
      m, "Mesh",
      "A triangle mesh: positions (float32 (N, 3)), triangles (uint32 (M, 3), counter-clockwise seen from "
      "outside), optional normals (float32 (N, 3)) and UVs (float32 (N, 2)). The array properties are read-only "
      "NumPy views of the C++ storage (no copy; each keeps the mesh alive); make a new Mesh from edited copies.")
      .def(py::init([](const py::object& positions, const py::object& triangles, const py::object& normals,
                       const py::object& uvs) {
             return std::make_shared<Mesh>(mesh_from_arrays(positions, triangles, normals, uvs));
           }),
           py::arg("positions"), py::arg("triangles"), py::arg("normals") = py::none(), py::arg("uvs") = py::none(),
           "A mesh from NumPy arrays, copied into the C++ mesh: positions float32 (N, 3), triangles uint32 (M, 3) "
           "indexing positions, normals float32 (N, 3) or None, uvs float32 (N, 2) or None. Raises ValueError "
           "naming the argument for another dtype or shape, an index past the positions, or a non-finite number.")
      .def_property_readonly(
          "positions", [](py::object self) { return positions_view(self, self.cast<const Mesh&>()); },
          "Vertex positions, a read-only float32 (N, 3) view.")
      .def_property_readonly(
          "triangles", [](py::object self) { return triangles_view(self, self.cast<const Mesh&>()); },
          "Triangles, a read-only uint32 (M, 3) view of vertex indices.")
      .def_property_readonly(
          "normals", [](py::object self) { return normals_view(self, self.cast<const Mesh&>()); },
          "Vertex normals, a read-only float32 (N, 3) view, or None when the mesh has none.")
      .def_property_readonly(
          "uvs", [](py::object self) { return uvs_view(self, self.cast<const Mesh&>()); },
          "Texture coordinates, a read-only float32 (N, 2) view, or None when the mesh has none.")
      .def_property_readonly(
          "vertex_count", [](const Mesh& mesh) { return mesh.positions.size(); }, "Number of vertices.")
      .def_property_readonly(
          "triangle_count", [](const Mesh& mesh) { return mesh.triangles.size(); }, "Number of triangles.")
      .def(
          "vertex_normals",
          [](const Mesh& mesh) {
            std::vector<glm::vec3> n = vertex_normals(mesh);
            py::array_t<float> out({static_cast<py::ssize_t>(n.size()), py::ssize_t{3}});
            if (!n.empty()) std::memcpy(out.mutable_data(), n.data(), n.size() * sizeof(glm::vec3));
            return out;
          },
          "Area-weighted vertex normals computed from the triangles (a new float32 (N, 3) array).")
      .def(py::self == py::self, "Equal when every position, normal, UV and triangle is.")
      .def(
          "__repr__",
          [](const Mesh& mesh) {
            return "<treekit.Mesh " + std::to_string(mesh.positions.size()) + " vertices, " +
                   std::to_string(mesh.triangles.size()) + " triangles>";
          },
          "A short description for the console.");

  // ---- tubes --------------------------------------------------------------------------------
  py::class_<TubePiece>(m, "TubePiece", "One closed piece of a tube mesh: a chain of branches stitched end to end.")
      .def_readonly("branches", &TubePiece::branches, "Branch indices, base to tip.")
      .def_readonly("first_vertex", &TubePiece::first_vertex, "First vertex of the piece in the mesh.")
      .def_readonly("vertex_count", &TubePiece::vertex_count, "Its number of vertices.")
      .def_readonly("first_triangle", &TubePiece::first_triangle, "First triangle of the piece in the mesh.")
      .def_readonly("triangle_count", &TubePiece::triangle_count, "Its number of triangles.")
      .def_readonly("turning", &TubePiece::turning, "Total turning of the axis over the rings, radians.");

  py::class_<TubeMeshObject, std::shared_ptr<TubeMeshObject>>(
      m, "TubeMesh",
      "Tube meshes of a tree's branches (tubes()): the mesh, with normals and UVs, and which branch each vertex "
      "and triangle belongs to. Accepted wherever a Mesh is (write_mesh also writes its UV poles and, to PLY, "
      "each vertex's branch, which bind() then uses).")
      .def_property_readonly(
          "mesh", [](const std::shared_ptr<TubeMeshObject>& self) { return member_ptr(self, self->tubes.mesh); },
          "The tube mesh (a Mesh sharing this object's memory).")
      .def_property_readonly(
          "triangle_branch",
          [](py::object self) { return vector_view(self, self.cast<const TubeMeshObject&>().tubes.triangle_branch); },
          "Per triangle: the branch index, a read-only uint32 view.")
      .def_property_readonly(
          "vertex_branch",
          [](py::object self) { return vector_view(self, self.cast<const TubeMeshObject&>().tubes.vertex_branch); },
          "Per vertex: the branch index, a read-only uint32 view.")
      .def_property_readonly(
          "vertex_u",
          [](py::object self) { return vector_view(self, self.cast<const TubeMeshObject&>().tubes.vertex_u); },
          "Per vertex: the curve parameter on its branch, a read-only float32 view.")
      .def_property_readonly(
          "poles", [](py::object self) { return vector_view(self, self.cast<const TubeMeshObject&>().tubes.poles); },
          "Vertices with no angle around (cap centres, apices), a read-only uint32 view.")
      .def_property_readonly(
          "pieces", [](const TubeMeshObject& t) { return t.tubes.pieces; },
          "The closed pieces (TubePiece), in the order of the tree's topology.")
      .def_property_readonly(
          "bark_color", [](const TubeMeshObject& t) { return color_tuple(t.bark_color); },
          "The tree's bark colour, written with the mesh.")
      .def(
          "__repr__",
          [](const TubeMeshObject& t) {
            return "<treekit.TubeMesh " + std::to_string(t.tubes.mesh.triangles.size()) + " triangles in " +
                   std::to_string(t.tubes.pieces.size()) + " pieces>";
          },
          "A short description for the console.");

  m.def(
      "tubes",
      [](const Tree& tree, float tolerance, int max_level, const std::string& junctions, const std::string& tip,
         int min_sides, int max_sides, float min_radius, py::object progress) {
        // The command line's ranges: finer tolerances make meshes beyond any memory.
        if (!(tolerance >= 1e-4f && tolerance <= 1e3f))
          throw InvalidParameter("tubes: tolerance: value " + number_text(tolerance) + " is outside [0.0001, 1000]");
        if (junctions != "stitch" && junctions != "overlap")
          throw InvalidParameter("tubes: junctions: expected 'stitch' or 'overlap', got '" + printable(junctions, 40) +
                                 "'");
        if (tip != "rounded" && tip != "flat")
          throw InvalidParameter("tubes: tip: expected 'rounded' or 'flat', got '" + printable(tip, 40) + "'");
        LongCall call(std::move(progress));
        TubeOptions options;
        options.tolerance = tolerance;
        options.max_level = max_level;
        options.junctions = junctions == "overlap" ? TubeOptions::Junctions::Overlap : TubeOptions::Junctions::Stitch;
        options.tip_cap = tip == "flat" ? TipCap::Flat : TipCap::Rounded;
        options.min_sides = min_sides;
        options.max_sides = max_sides;
        options.min_radius = min_radius;
        options.progress = call.progress();
        auto out = std::make_shared<TubeMeshObject>();
        out->tubes = call.run([&] { return make_tubes(tree, options); });
        out->holders.branch.reserve(out->tubes.vertex_branch.size());
        for (std::uint32_t b : out->tubes.vertex_branch)
          out->holders.branch.push_back(static_cast<std::int32_t>(tree.branches[b].id));
        out->bark_color = tree.style.bark_color;
        return out;
      },
      py::arg("tree"), py::kw_only(), py::arg("tolerance") = TubeOptions{}.tolerance,
      py::arg("max_level") = TubeOptions{}.max_level, py::arg("junctions") = "stitch", py::arg("tip") = "rounded",
      py::arg("min_sides") = TubeOptions{}.min_sides, py::arg("max_sides") = TubeOptions{}.max_sides,
      py::arg("min_radius") = TubeOptions{}.min_radius, py::arg("progress") = py::none(),
      "Tube meshes of the tree's branches (TubeMesh), as `treekit mesh` makes them: every piece closed and "
      "outward, branches that continue one another stitched. tolerance: largest distance to the ideal tube, "
      "metres (0.0001..1000). max_level: leave out branches above this level (-1: all). junctions: 'stitch' or "
      "'overlap' (every branch its own tube). tip: 'rounded' or 'flat'. min_sides/max_sides bound the sides of a "
      "ring; branches thinner than min_radius metres are left out. progress: None or a callable (stage, fraction). "
      "Runs without the GIL; Ctrl-C raises treekit.Cancelled.");

  // ---- leaves -------------------------------------------------------------------------------
  py::class_<LeavesObject, std::shared_ptr<LeavesObject>>(
      m, "Leaves",
      "A tree's leaves as instances of one prototype mesh (leaves()): position, rotation and scale per leaf. "
      "write_mesh writes them to GLB as its glb says (merged, instanced with EXT_mesh_gpu_instancing, or both) and to "
      "OBJ as geometry.")
      .def_property_readonly(
          "prototype", [](const std::shared_ptr<LeavesObject>& self) { return member_ptr(self, self->prototype); },
          "The prototype Mesh, in prototype space (stalk at the origin, tip at z = 1).")
      .def_property_readonly(
          "count", [](const LeavesObject& l) { return l.instances.size(); }, "Number of leaf instances.")
      .def_property_readonly(
          "leaf",
          [](py::object self) {
            const auto& v = self.cast<const LeavesObject&>().instances;
            return column_view<std::uint32_t>(self, v.empty() ? nullptr : &v.front().leaf, v.size(),
                                              sizeof(LeafInstance));
          },
          "Per instance: its index in Tree.leaves, a read-only uint32 (n,) view.")
      .def_property_readonly(
          "positions",
          [](py::object self) {
            const auto& v = self.cast<const LeavesObject&>().instances;
            return rows_view<float>(self, v.empty() ? nullptr : &v.front().position, v.size(), 3, sizeof(LeafInstance));
          },
          "Per instance: the stalk's position, a read-only float32 (n, 3) view.")
      .def_property_readonly(
          "rotations",
          [](py::object self) {
            const auto& v = self.cast<const LeavesObject&>().instances;
            return rows_view<float>(self, v.empty() ? nullptr : &v.front().rotation, v.size(), 4, sizeof(LeafInstance));
          },
          "Per instance: the unit rotation quaternion (x, y, z, w), a read-only float32 (n, 4) view.")
      .def_property_readonly(
          "scales",
          [](py::object self) {
            const auto& v = self.cast<const LeavesObject&>().instances;
            return column_view<float>(self, v.empty() ? nullptr : &v.front().scale, v.size(), sizeof(LeafInstance));
          },
          "Per instance: the blade length in metres, a read-only float32 (n,) view.")
      .def_property_readonly(
          "merged", [](const LeavesObject& l) { return l.glb == LeafLayout::Merged; },
          "True when written as one merged mesh only, even to GLB.")
      .def_property_readonly(
          "glb", [](const LeavesObject& l) { return std::string(leaf_layout_name(l.glb)); },
          "How a GLB holds them: 'both', 'instanced' or 'merged'.")
      .def_property_readonly(
          "leaf_color", [](const LeavesObject& l) { return color_tuple(l.leaf_color); },
          "The tree's leaf colour, written with the leaves.")
      .def(
          "mesh", [](const LeavesObject& l) { return std::make_shared<Mesh>(merge_leaves(l.prototype, l.instances)); },
          "Every instance's copy of the prototype in one new Mesh (normals rotated, UVs kept).");

  m.def(
      "leaves",
      [](const Tree& tree, const py::object& shape, int max_level, bool merged, const std::string& glb) {
        return make_leaves(tree, shape, max_level, merged, glb);
      },
      py::arg("tree"), py::kw_only(), py::arg("shape") = py::none(), py::arg("max_level") = -1,
      py::arg("merged") = false, py::arg("glb") = "both",
      "The tree's leaves (Leaves), as `treekit mesh` places them. shape: None for the tree's style ('custom' "
      "falls back to 'blade'), 'quad', 'blade', a Mesh in prototype space, or an OBJ/PLY prototype file. "
      "max_level: leave out leaves on branches above this level (-1: all). glb: how a GLB holds them, as `treekit "
      "mesh --leaves`: 'both' (merged in the default scene, which every importer shows, and instanced in a second), "
      "'instanced' or 'merged'; merged=True is glb='merged'.");

  // ---- files --------------------------------------------------------------------------------
  py::class_<MeshPartsObject, std::shared_ptr<MeshPartsObject>>(
      m, "MeshParts",
      "A mesh file read with its leaf cards apart from the bark (read_mesh_parts()), and the vertex holders a "
      "treekit PLY carries. Accepted wherever a Mesh is: it stands for its bark.")
      .def_property_readonly(
          "bark", [](const std::shared_ptr<MeshPartsObject>& self) { return member_ptr(self, self->parts.bark); },
          "The bark Mesh.")
      .def_property_readonly(
          "leaves", [](const std::shared_ptr<MeshPartsObject>& self) { return member_ptr(self, self->parts.leaves); },
          "The leaf cards Mesh (OBJ object, group or material \"leaves\").")
      .def_property_readonly(
          "holders",
          [](py::object self) -> py::object {
            const VertexHolders& h = self.cast<const MeshPartsObject&>().parts.bark_holders;
            if (h.empty()) return py::none();
            return vector_view(self, h.branch);
          },
          "Per bark vertex: the id of the branch that carries it (-1: the hero surface), a read-only int32 view; "
          "None when the file does not say (only treekit's PLY does).");

  m.def(
      "read_mesh",
      [](const std::filesystem::path& path, const std::string& up) {
        MeshReadOptions options;
        options.obj_up = parse_up(up, true, "read_mesh");
        return std::make_shared<Mesh>(read_mesh(path, options));
      },
      py::arg("path"), py::kw_only(), py::arg("up") = "auto",
      "Every triangle of an OBJ or PLY file (by extension) as one Mesh, in treekit's axes (Z up). up (OBJ only): "
      "'auto' reads treekit's own Z-up OBJ files as they are and any other OBJ as Y up; 'y' or 'z' forces. "
      "Raises treekit.FileError \"<file>:<line>: <problem>\" for anything it cannot trust.");
  m.def(
      "read_mesh_parts",
      [](const std::filesystem::path& path, const std::string& up) {
        MeshReadOptions options;
        options.obj_up = parse_up(up, true, "read_mesh_parts");
        auto out = std::make_shared<MeshPartsObject>();
        out->parts = read_mesh_parts(path, options);
        return out;
      },
      py::arg("path"), py::kw_only(), py::arg("up") = "auto",
      "An OBJ or PLY file as MeshParts: leaf cards apart from the bark, each part keeping only the vertices its "
      "triangles use, plus the vertex holders of a treekit PLY.");

  m.def(
      "write_mesh",
      [](const std::filesystem::path& path, const py::object& mesh, const py::object& leaves, bool normals, bool uvs,
         const std::string& up, const std::optional<std::string>& description, const std::optional<Color>& bark_color,
         const std::optional<Color>& leaf_color, float obj_precision, bool obj_relative_indices) {
        const MeshSource source = mesh_source(mesh, "write_mesh: mesh");
        if (!std::isfinite(obj_precision) || obj_precision < 0.0f)
          throw InvalidParameter("write_mesh: obj_precision: must be a finite distance >= 0 (metres), got " +
                                 std::to_string(obj_precision));
        const MeshFormat format = mesh_format(path);
        if (!leaves.is_none() && !py::isinstance<LeavesObject>(leaves))
          throw py::type_error("write_mesh: leaves: expected treekit.Leaves or None");
        const LeavesObject* leaf_object = leaves.is_none() ? nullptr : leaves.cast<const LeavesObject*>();
        if (format == MeshFormat::Obj) refuse_foreign_materials(path);
        MeshWriteOptions options;
        options.normals = normals;
        options.uvs = uvs;
        options.obj_up = parse_up(up, false, "write_mesh");
        options.obj_precision = obj_precision;
        options.obj_relative_indices = obj_relative_indices;
        options.description = description.value_or(source.description);
        // A MeshScene owns its meshes: the bark is copied into it (and the leaves merged or
        // copied), so the file is written without the GIL from data no other thread touches.
        MeshScene scene;
        scene.bark = *source.mesh;
        if (source.poles) scene.bark_uv_poles = *source.poles;
        if (source.holders) scene.bark_holders = *source.holders;
        scene.bark_color = bark_color ? to_vec3(*bark_color) : source.bark_color;
        scene.leaf_color = leaf_color ? to_vec3(*leaf_color) : leaf_object ? leaf_object->leaf_color : scene.leaf_color;
        py::gil_scoped_release release;
        if (leaf_object && !leaf_object->instances.empty())
          set_scene_leaves(scene, leaf_object->prototype, leaf_object->instances, leaf_object->glb, format);
        OutputGroup files;  // an OBJ and its .mtl appear together
        write_scene(path, scene, options);
        files.commit();
      },
      py::arg("path"), py::arg("mesh"), py::arg("leaves") = py::none(), py::kw_only(),
      py::arg("normals") = MeshWriteOptions{}.normals, py::arg("uvs") = MeshWriteOptions{}.uvs, py::arg("up") = "y",
      py::arg("description") = py::none(), py::arg("bark_color") = py::none(), py::arg("leaf_color") = py::none(),
      py::arg("obj_precision") = MeshWriteOptions{}.obj_precision,
      py::arg("obj_relative_indices") = MeshWriteOptions{}.obj_relative_indices,
      "Write a mesh (Mesh, TubeMesh, HeroMesh or MeshParts) and optionally Leaves to OBJ, PLY or GLB, by "
      "extension, atomically (an OBJ and its .mtl appear together; an OBJ never replaces a .mtl treekit did not "
      "write). GLB: Y up, bark and leaf materials, leaves as Leaves.glb says. OBJ: Y up (up='z' keeps "
      "treekit's axes), leaves as the object \"leaves\". PLY: Z up, leaves after the bark as faces "
      "marked leaf 1, with each bark vertex's branch for a TubeMesh or HeroMesh. normals/uvs=False leave them out. "
      "obj_precision (metres, 0: exact) rounds OBJ numbers to the fewest decimals that keep every vertex within it; "
      "obj_relative_indices=False writes absolute OBJ indices. "
      "Colours default to the tree's style (bark_color, leaf_color: (r, g, b) sRGB 0..1).");
}

}  // namespace treekit::python
