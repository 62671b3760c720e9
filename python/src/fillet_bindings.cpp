// treekit::fillet: hero meshes, the branch union voxelized with junction fillets.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>

#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "common.h"
#include "treekit/fillet/hero_mesh.h"
#include "treekit/fillet/whole_tree_hero.h"
#include "treekit/skin/bark_uvs.h"
#include "treekit/skin/skin_bind.h"
#include "treekit/tree/errors.h"

namespace treekit::python {
namespace {

void require(bool ok, const std::string& option, const std::string& rule, double value) {
  if (!ok) throw InvalidParameter("make_hero_mesh: " + option + ": value " + number_text(value) + " " + rule);
}

}  // namespace

// Runs `make` (a hero maker) in `call` and fills the object as the fillet command writes it.
template <typename Make>
std::shared_ptr<HeroMeshObject> hero_object(const Tree& tree, LongCall& call, Make&& make) {
  auto out = std::make_shared<HeroMeshObject>();
  call.run([&] {
    HeroMesh hero = make();
    out->holders = hero_vertex_holders(tree, hero);
    out->summary = std::move(hero.summary);
    out->twig_branch = std::move(hero.twig_branch);
    out->hero = std::move(hero.hero);
    out->twigs = std::move(hero.twigs);
    // As the fillet command writes it by default: hero surface and twigs in one bark,
    // textured by the bark charts at the default scale (the tubes' own UVs left out).
    out->combined = out->hero;
    if (!out->twigs.empty()) {
      Mesh twig_copy = out->twigs;
      twig_copy.uvs.clear();
      append(out->combined, twig_copy);
    }
    BarkUvOptions uv_options;
    uv_options.bind.may_hold = holders_may_hold(tree, out->holders, out->combined.positions.size());
    out->combined.corner_uvs = bark_uvs(out->combined, tree, uv_options).corner_uvs;
    return 0;
  });
  out->bark_color = tree.style.bark_color;
  return out;
}

void init_fillet(py::module_& m) {
  py::class_<HeroStage>(m, "HeroStage", "One stage of the hero mesh pipeline and its time.")
      .def_readonly("name", &HeroStage::name, "Stage name (shapes, fillets, voxelize, extract, clean, refine, ...).")
      .def_readonly("seconds", &HeroStage::seconds, "Wall time, seconds.")
      .def_readonly(
          "peak_bytes", &HeroStage::peak_bytes,
          "The process's peak resident memory when the stage ended, bytes (the stage where it rises set it).");

  py::class_<HeroMeshSummary>(m, "HeroMeshSummary", "What make_hero_mesh() did, stage by stage.")
      .def_readonly("voxel", &HeroMeshSummary::voxel, "Voxel size used, metres.")
      .def_readonly("shapes", &HeroMeshSummary::shapes, "Branches voxelized.")
      .def_readonly("crossing_branches", &HeroMeshSummary::crossing_branches,
                    "Branches thick enough but crossing another: left as tubes.")
      .def_readonly("stub_branches", &HeroMeshSummary::stub_branches,
                    "Branches thick enough but too short outside their parent: left as tubes.")
      .def_readonly("cut_branches", &HeroMeshSummary::cut_branches,
                    "Whole-tree hero: limbs cut short before a crossing, the rest tubes.")
      .def_readonly("junctions", &HeroMeshSummary::junctions, "Junctions filleted.")
      .def_readonly("limited_fillets", &HeroMeshSummary::limited_fillets,
                    "Fillets reduced to keep clear of a neighbour.")
      .def_readonly("estimated_voxels", &HeroMeshSummary::estimated_voxels, "Narrow-band voxels estimated up front.")
      .def_readonly("estimated_faces", &HeroMeshSummary::estimated_faces, "Faces estimated up front (the budget's).")
      .def_readonly("coarsened_from_voxel", &HeroMeshSummary::coarsened_from_voxel,
                    "The trunk's voxel before it was coarsened to the face budget (0: not coarsened).")
      .def_readonly("active_voxels", &HeroMeshSummary::active_voxels, "Narrow-band voxels made.")
      .def_readonly("bricks", &HeroMeshSummary::bricks, "8^3 bricks made.")
      .def_readonly("extracted_faces", &HeroMeshSummary::extracted_faces, "Triangles extracted.")
      .def_readonly("faces_before", &HeroMeshSummary::faces_before, "Triangles after cleaning.")
      .def_readonly("faces_after", &HeroMeshSummary::faces_after, "Triangles after decimation.")
      .def_readonly("decimation_error", &HeroMeshSummary::decimation_error, "Measured decimation error, metres.")
      .def_readonly("twig_faces", &HeroMeshSummary::twig_faces, "Triangles of the twig tubes.")
      .def_readonly("fit_dropped", &HeroMeshSummary::fit_dropped,
                    "Every patch of the whole-tree hero was made again without its fit, which crossed the surface.")
      .def_readonly("unfitted_patches", &HeroMeshSummary::unfitted_patches,
                    "Whole-tree hero: patches made again without their fit, which crossed the surface.")
      .def_readonly("coarsened_from_min_radius", &HeroMeshSummary::coarsened_from_min_radius,
                    "The whole-tree hero's limit before it was raised to fit the face budget, metres (0: not raised).")
      .def_readonly("hero_min_radius", &HeroMeshSummary::hero_min_radius,
                    "Whole-tree hero: the base radius limit in metres (0 for the uniform grid).")
      .def_readonly("eligible_junctions", &HeroMeshSummary::eligible_junctions,
                    "Whole-tree hero: junctions between two branches on the hero surface.")
      .def_readonly("hugging_junctions", &HeroMeshSummary::hugging_junctions,
                    "Whole-tree hero: children left as tubes because they run along their parent.")
      .def_readonly("base_junctions", &HeroMeshSummary::base_junctions,
                    "Whole-tree hero: children left as tubes because their span would reach the parent's base.")
      .def_readonly("thin_junctions", &HeroMeshSummary::thin_junctions,
                    "Whole-tree hero: children left as tubes, too thin for their patch's voxel.")
      .def_readonly("unjoined_junctions", &HeroMeshSummary::unjoined_junctions,
                    "Whole-tree hero: children left as tubes because their patch did not close.")
      .def_readonly("unjoined_reasons", &HeroMeshSummary::unjoined_reasons, "Why those patches did not close.")
      .def_readonly("patches", &HeroMeshSummary::patches, "Whole-tree hero: junction patches meshed.")
      .def_readonly("window_junctions", &HeroMeshSummary::window_junctions,
                    "Whole-tree hero: junctions filleted in a window of their parent's tube.")
      .def_readonly("tube_faces", &HeroMeshSummary::tube_faces, "Whole-tree hero: faces of the tube spans.")
      .def_readonly("patch_faces_extracted", &HeroMeshSummary::patch_faces_extracted,
                    "Whole-tree hero: junction patches' faces as extracted and fitted.")
      .def_readonly("patch_faces", &HeroMeshSummary::patch_faces,
                    "Whole-tree hero: junction patches' faces after decimating each inside its cuts.")
      .def_readonly("refined_splits", &HeroMeshSummary::refined_splits, "Edges split to fit the exact surface.")
      .def_readonly("refine_max_move", &HeroMeshSummary::refine_max_move, "Largest vertex projection, metres.")
      .def_readonly("stems", &HeroMeshSummary::stems,
                    "A clump's stems, each filleted on its own (0 for a tree on one trunk).")
      .def_readonly("tube_stems", &HeroMeshSummary::tube_stems,
                    "Of a clump's stems, those too thin for the hero surface: all tubes.")
      .def_readonly("stages", &HeroMeshSummary::stages, "A HeroStage per stage, in order.")
      .def("total_seconds", &HeroMeshSummary::total_seconds, "Sum of the stages' times, seconds.")
      .def("line", &summary_line, "The one-line summary `treekit fillet` prints.")
      .def("__str__", &summary_line, "The one-line summary, as line() gives it.");

  py::class_<HeroMeshObject, std::shared_ptr<HeroMeshObject>>(
      m, "HeroMesh",
      "A hero mesh (make_hero_mesh()): the filleted surface of the voxelized branches, the twig tubes of the "
      "thinner ones, and both together as `treekit fillet` writes them. Accepted wherever a Mesh is (it stands "
      "for `mesh`); write_mesh to PLY records which branches carry each vertex, so bind() of the file or of "
      "this object never lets a thin branch fold the surface.")
      .def_property_readonly(
          "hero", [](const std::shared_ptr<HeroMeshObject>& self) { return member_ptr(self, self->hero); },
          "The hero surface: one closed component with normals (a Mesh sharing this object's memory).")
      .def_property_readonly(
          "twigs", [](const std::shared_ptr<HeroMeshObject>& self) { return member_ptr(self, self->twigs); },
          "The twig tubes: closed pieces (a Mesh sharing this object's memory).")
      .def_property_readonly(
          "mesh", [](const std::shared_ptr<HeroMeshObject>& self) { return member_ptr(self, self->combined); },
          "Hero surface then twigs in one Mesh, as the fillet command writes it (bark UVs per triangle corner, "
          "bark_uvs.h, at the default 0.5 m a texture repeat).")
      .def_property_readonly(
          "twig_branch",
          [](py::object self) { return vector_view(self, self.cast<const HeroMeshObject&>().twig_branch); },
          "Per twig vertex: the branch index of its tube, a read-only uint32 view.")
      .def_property_readonly(
          "holders",
          [](py::object self) { return vector_view(self, self.cast<const HeroMeshObject&>().holders.branch); },
          "Per vertex of `mesh`: the id of the branch that carries it, -1 on the hero surface (a read-only int32 "
          "view).")
      .def_property_readonly(
          "hero_branches",
          [](py::object self) { return vector_view(self, self.cast<const HeroMeshObject&>().holders.hero_branches); },
          "Ids of the branches that carry the hero surface (the voxelized ones), a read-only uint32 view.")
      .def_readonly("summary", &HeroMeshObject::summary, "The HeroMeshSummary.")
      .def(
          "summary_line", [](const HeroMeshObject& h) { return summary_line(h.summary); },
          "The one-line summary `treekit fillet` prints (voxels, faces, error, stage times).")
      .def(
          "__repr__",
          [](const HeroMeshObject& h) {
            return "<treekit.HeroMesh " + std::to_string(h.hero.triangles.size()) + " hero triangles, " +
                   std::to_string(h.twigs.triangles.size()) + " twig triangles>";
          },
          "A short description for the console.");

  m.def("summary_line", &summary_line, py::arg("summary"), "The one-line summary of a HeroMeshSummary.");

  const WholeTreeHeroOptions whole;
  m.def(
      "make_whole_tree_hero",
      [](const Tree& tree, float min_radius, float min_radius_fraction, float fillet, float window_rings,
         std::size_t max_faces, bool coarsen_to_budget, std::size_t target_faces, double max_error, bool twigs,
         py::object progress) {
        require(std::isfinite(min_radius) && min_radius >= 0.0f, "min_radius",
                "is not a non-negative number of metres (0: from min_radius_fraction)", min_radius);
        require(min_radius_fraction > 0.0f && min_radius_fraction <= 1.0f, "min_radius_fraction", "is outside (0, 1]",
                min_radius_fraction);
        require(std::isfinite(fillet) && fillet >= 0.0f, "fillet", "is negative", fillet);
        require(std::isfinite(window_rings) && window_rings >= 0.0f, "window_rings", "is negative", window_rings);
        require(std::isfinite(max_error) && max_error >= 0.0, "max_error", "is negative", max_error);
        if (target_faces > 0 && max_error > 0.0)
          throw InvalidParameter("make_whole_tree_hero: give target_faces or max_error, not both");
        LongCall call(std::move(progress));
        WholeTreeHeroOptions options;
        options.min_radius = min_radius;
        options.min_radius_fraction = min_radius_fraction;
        options.fillet.fillet = fillet;
        options.window_ring_spacing = window_rings;
        options.max_faces = max_faces;
        options.coarsen_to_budget = coarsen_to_budget;
        options.target_faces = target_faces;
        options.max_error = max_error;
        options.twigs = twigs;
        options.progress = call.progress();
        return hero_object(tree, call, [&] { return make_whole_tree_hero(tree, options); });
      },
      py::arg("tree"), py::kw_only(), py::arg("min_radius") = whole.min_radius,
      py::arg("min_radius_fraction") = whole.min_radius_fraction, py::arg("fillet") = whole.fillet.fillet,
      py::arg("window_rings") = whole.window_ring_spacing, py::arg("max_faces") = whole.max_faces,
      py::arg("coarsen_to_budget") = whole.coarsen_to_budget, py::arg("target_faces") = whole.target_faces,
      py::arg("max_error") = whole.max_error, py::arg("twigs") = whole.twigs, py::arg("progress") = py::none(),
      "The whole-tree hero (HeroMesh), as `treekit fillet --hero-min-radius` makes it: every branch whose base "
      "radius is at least min_radius metres (0: min_radius_fraction of the trunk's base radius) is on one closed "
      "surface, each junction filleted on a grid of its own and zipped to swept tubes; the summary counts the "
      "junctions filleted and those left as tubes, with why. window_rings: the tubes' rings at most this many "
      "child radii apart round each junction (0: the tolerance alone places them), as --window-rings. "
      "max_faces: refuse an estimate above it (0: 6M), or with coarsen_to_budget raise the limit until it fits "
      "(as `treekit fillet` does with its default limit). "
      "Runs without the GIL; Ctrl-C raises treekit.Cancelled.");

  const HeroMeshOptions defaults;
  m.def(
      "make_hero_mesh",
      [](const Tree& tree, float voxel, float voxels_per_trunk_radius, float fillet, float min_radius_voxels,
         std::size_t target_faces, double max_error, std::uint64_t max_voxels, std::size_t max_faces, bool twigs,
         float chord_tolerance_voxels, float band_voxels, float tube_tolerance, py::object progress) {
        // The command line's checks of the same options.
        require(std::isfinite(voxel) && voxel >= 0.0f, "voxel",
                "is not a positive number of metres (0: from the trunk)", voxel);
        require(std::isfinite(voxels_per_trunk_radius) && voxels_per_trunk_radius > 0.0f, "voxels_per_trunk_radius",
                "is not positive", voxels_per_trunk_radius);
        require(std::isfinite(fillet) && fillet >= 0.0f, "fillet", "is negative", fillet);
        require(min_radius_voxels >= 1.0f && min_radius_voxels <= 1000.0f, "min_radius_voxels", "is outside [1, 1000]",
                min_radius_voxels);
        require(std::isfinite(max_error) && max_error >= 0.0, "max_error", "is negative", max_error);
        require(std::isfinite(tube_tolerance) && tube_tolerance >= 1e-4f && tube_tolerance <= 1e3f, "tube_tolerance",
                "is outside [0.0001, 1000]", tube_tolerance);
        if (target_faces > 0 && max_error > 0.0)
          throw InvalidParameter("make_hero_mesh: give target_faces or max_error, not both");
        LongCall call(std::move(progress));
        HeroMeshOptions options;
        options.shape.voxel = voxel;
        options.shape.voxels_per_trunk_radius = voxels_per_trunk_radius;
        options.shape.min_radius_voxels = min_radius_voxels;
        options.fillet.fillet = fillet;
        options.target_faces = target_faces;
        options.max_error = max_error;
        options.max_voxels = max_voxels;
        options.max_faces = max_faces;
        options.twigs = twigs;
        options.chord_tolerance_voxels = chord_tolerance_voxels;
        options.band_voxels = band_voxels;
        options.tube_tolerance = tube_tolerance;
        options.progress = call.progress();
        return hero_object(tree, call, [&] { return make_hero_mesh(tree, options); });
      },
      py::arg("tree"), py::kw_only(), py::arg("voxel") = defaults.shape.voxel,
      py::arg("voxels_per_trunk_radius") = defaults.shape.voxels_per_trunk_radius,
      py::arg("fillet") = defaults.fillet.fillet, py::arg("min_radius_voxels") = defaults.shape.min_radius_voxels,
      py::arg("target_faces") = defaults.target_faces, py::arg("max_error") = defaults.max_error,
      py::arg("max_voxels") = defaults.max_voxels, py::arg("max_faces") = defaults.max_faces,
      py::arg("twigs") = defaults.twigs, py::arg("chord_tolerance_voxels") = defaults.chord_tolerance_voxels,
      py::arg("band_voxels") = defaults.band_voxels, py::arg("tube_tolerance") = defaults.tube_tolerance,
      py::arg("progress") = py::none(),
      "The hero mesh of a tree (HeroMesh), as `treekit fillet` makes it: the union of the branch shapes "
      "voxelized with a collar of `fillet` x the child radius at every junction, extracted, cleaned, fitted to "
      "the exact surface and optionally decimated; branches thinner than min_radius_voxels stay tubes (twigs=False "
      "drops them). voxel: size in metres (0: trunk base radius / voxels_per_trunk_radius). target_faces or "
      "max_error (metres) decimate. max_voxels: refuse voxel sizes needing more (0: from the memory budget). "
      "max_faces: the face budget before decimation (0: 8M); a voxel from the trunk is coarsened to fit it. "
      "progress: None or a callable (stage, fraction). Runs without the GIL; Ctrl-C raises treekit.Cancelled.");
}

}  // namespace treekit::python
