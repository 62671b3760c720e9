// treekit::skin: binding a mesh to the curves of its rest tree, deforming it with a posed tree.

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include "common.h"
#include "treekit/mesh/leaves.h"
#include "treekit/skin/skin_bind.h"
#include "treekit/skin/skin_deform.h"
#include "treekit/skin/skin_io.h"

namespace treekit::python {
namespace {

// A binding, and the report of the bind() that made it (a skin read from a file has none).
struct SkinObject {
  SkinBinding skin;
  std::optional<BindReport> report;
};

// Everything deformation needs, made once for many poses.
struct SkinRigObject {
  std::shared_ptr<SkinObject> skin;
  SkinRig rig;
};

py::dtype influence_dtype() {
  return record_dtype({{"branch", "<u4", offsetof(SkinInfluence, branch)},
                       {"u", "<f4", offsetof(SkinInfluence, u)},
                       {"offset", "(3,)<f4", offsetof(SkinInfluence, offset)},
                       {"weight", "<f4", offsetof(SkinInfluence, weight)}},
                      sizeof(SkinInfluence));
}

std::shared_ptr<Mesh> deform_with(const SkinRigObject& r, const Tree& posed) {
  py::gil_scoped_release release;
  const SkinPose pose = make_skin_pose(r.rig, posed);
  return std::make_shared<Mesh>(deformed_mesh(r.skin->skin, r.rig, pose));
}

std::shared_ptr<SkinRigObject> make_rig(std::shared_ptr<SkinObject> skin, const Tree& rest) {
  auto out = std::make_shared<SkinRigObject>();
  out->skin = std::move(skin);
  py::gil_scoped_release release;
  out->rig = make_skin_rig(out->skin->skin, rest);
  return out;
}

}  // namespace

void init_skin(py::module_& m) {
  py::class_<BindReport>(m, "BindReport", "What bind() found.")
      .def_readonly("vertices", &BindReport::vertices, "Vertices bound.")
      .def_readonly("far_vertices", &BindReport::far_vertices,
                    "Vertices beyond every branch's reach, bound to the nearest tube.")
      .def_readonly("blended_vertices", &BindReport::blended_vertices, "Vertices with more than one influence.")
      .def_readonly("max_surface_distance", &BindReport::max_surface_distance,
                    "Largest distance of a vertex from its primary branch's tube surface, metres.");

  py::class_<SkinObject, std::shared_ptr<SkinObject>>(
      m, "Skin",
      "A mesh bound to the branch curves of its rest tree (bind(), read_skin()): per vertex up to four influences "
      "(branch, u, offset in the rest frame at u, weight), tied to the tree by a checksum.")
      .def_property_readonly(
          "mesh", [](const std::shared_ptr<SkinObject>& self) { return member_ptr(self, self->skin.mesh); },
          "The bound mesh in its rest pose (a Mesh sharing this object's memory).")
      .def_property_readonly(
          "vertex_count", [](const SkinObject& s) { return s.skin.vertex_count(); }, "Number of bound vertices.")
      .def_property_readonly(
          "branch_count", [](const SkinObject& s) { return s.skin.branch_count; }, "Branches of the rest tree.")
      .def_property_readonly(
          "tree_checksum", [](const SkinObject& s) { return s.skin.tree_checksum; },
          "skin_tree_checksum() of the rest tree.")
      .def_property_readonly(
          "influence_offsets",
          [](py::object self) { return vector_view(self, self.cast<const SkinObject&>().skin.influence_offsets); },
          "Influences of vertex v are influences[influence_offsets[v]:influence_offsets[v + 1]] (a read-only uint32 "
          "view of vertex_count + 1 entries).")
      .def_property_readonly(
          "influences",
          [](py::object self) {
            const auto& v = self.cast<const SkinObject&>().skin.influences;
            return records_view(self, influence_dtype(), v.data(), v.size());
          },
          "Every influence as a read-only structured array (a view) with fields branch (uint32 index in the rest "
          "tree), u (float32), offset (float32 (3,), in the branch's rest frame: normal, binormal, tangent) and "
          "weight (float32; a vertex's weights sum to 1).")
      .def_readonly("report", &SkinObject::report,
                    "The BindReport of the bind() that made it, or None (read from a file).")
      .def(
          "write", [](const SkinObject& s, const std::filesystem::path& path) { write_skin(s.skin, path); },
          py::arg("path"), "Write the skin as a .skin file, atomically.")
      .def(
          "__repr__",
          [](const SkinObject& s) {
            return "<treekit.Skin " + std::to_string(s.skin.vertex_count()) + " vertices, " +
                   std::to_string(s.skin.influences.size()) + " influences>";
          },
          "A short description for the console.");

  m.def("skin_tree_checksum", &skin_tree_checksum, py::arg("rest"),
        "The checksum of what a binding depends on in the rest tree (branch ids, parents, parent_u, CVs).");

  const BindOptions defaults;
  m.def(
      "bind",
      [](const py::object& mesh, const Tree& rest, float reach, float blend, int max_influences, int pieces_per_segment,
         py::object progress) {
        const MeshSource source = mesh_source(mesh, "bind: mesh");
        // bind_skin takes a mesh of its own: the source belongs to its Python object.
        Mesh copy = *source.mesh;
        if (copy.normals.empty() && !copy.positions.empty()) copy.normals = vertex_normals(copy);
        LongCall call(std::move(progress));
        BindOptions options;
        options.reach = reach;
        options.blend = blend;
        options.max_influences = max_influences;
        options.pieces_per_segment = pieces_per_segment;
        options.progress = call.progress();
        // The mesh's maker knows which branches may carry each vertex (a tube's own branch,
        // the hero surface's voxelized branches): that is not guessed from geometry.
        if (source.holders && !source.holders->empty())
          options.may_hold = holders_may_hold(rest, *source.holders, copy.positions.size());
        auto out = std::make_shared<SkinObject>();
        BindResult result = call.run([&] { return bind_skin(std::move(copy), rest, options); });
        out->skin = std::move(result.skin);
        out->report = result.report;
        return out;
      },
      py::arg("mesh"), py::arg("rest"), py::kw_only(), py::arg("reach") = defaults.reach,
      py::arg("blend") = defaults.blend, py::arg("max_influences") = defaults.max_influences,
      py::arg("pieces_per_segment") = defaults.pieces_per_segment, py::arg("progress") = py::none(),
      "Bind a mesh to the branch curves of its rest tree (Skin), as `treekit bind` does. mesh: a Mesh, a "
      "TubeMesh or HeroMesh (their vertices are carried only by the branches that made them), or MeshParts "
      "(the bark; a treekit PLY's holders are used). Normals are computed when the mesh has none. reach: a branch "
      "holds vertices within this many of its radii; blend: width of the parent-child blend at junctions in child "
      "radii; max_influences: 1..4. progress: None or a callable (stage, fraction). Runs without the GIL; Ctrl-C "
      "raises treekit.Cancelled.");

  m.def(
      "read_skin",
      [](const std::filesystem::path& path) {
        auto out = std::make_shared<SkinObject>();
        out->skin = read_skin(path);
        return out;
      },
      py::arg("path"), "Read a .skin file; raises treekit.FileError naming the file for anything it cannot trust.");
  m.def(
      "write_skin", [](const SkinObject& skin, const std::filesystem::path& path) { write_skin(skin.skin, path); },
      py::arg("skin"), py::arg("path"), "Write a skin as a .skin file, atomically.");

  py::class_<SkinRigObject, std::shared_ptr<SkinRigObject>>(
      m, "SkinRig", "A skin made ready to follow poses of its rest tree: make it once, then deform() every frame.")
      .def(py::init(&make_rig), py::arg("skin"), py::arg("rest"),
           "Prepare `skin` for deformation with poses of `rest`; raises treekit.InvalidParameter naming both "
           "checksums when the skin was bound to another tree.")
      .def("deform", &deform_with, py::arg("posed"),
           "The bound mesh following `posed` (a pose of the rest tree: same branches), with dual-quaternion "
           "blending: a new Mesh with deformed positions and normals. Runs without the GIL.")
      .def(
          "leaves",
          [](const SkinRigObject& r, const Tree& posed) {
            auto out = std::make_shared<LeavesObject>();
            const Tree& rest = r.rig.rest;
            LeafPrototypeOptions prototype;
            prototype.aspect = rest.style.leaf_aspect;
            out->prototype = make_leaf_prototype(
                rest.style.leaf_shape == LeafShape::Custom ? LeafShape::Blade : rest.style.leaf_shape, prototype);
            out->leaf_color = rest.style.leaf_color;
            py::gil_scoped_release release;
            const std::vector<char> kept = carried_leaves(r.skin->skin, rest);
            const SkinPose pose = make_skin_pose(r.rig, posed);
            for (const LeafInstance& leaf : posed_leaves(r.rig, pose))
              if (kept[leaf.leaf]) out->instances.push_back(leaf);
            return out;
          },
          py::arg("posed"),
          "The rest tree's leaves on the posed curves (Leaves), as `treekit deform` writes them: only those on bark "
          "the skin carries.")
      .def_property_readonly(
          "skin", [](const SkinRigObject& r) { return r.skin; }, "The Skin this rig deforms.");

  m.def(
      "deform",
      [](const std::shared_ptr<SkinObject>& skin, const Tree& rest, const Tree& posed) {
        return deform_with(*make_rig(skin, rest), posed);
      },
      py::arg("skin"), py::arg("rest"), py::arg("posed"),
      "The bound mesh of `skin` (bound to `rest`) following `posed`, a pose of `rest` (e.g. pose(rest, forces, t)): "
      "a new Mesh. For many frames make a SkinRig once. Runs without the GIL.");
}

}  // namespace treekit::python
