// treekit::tree: species parameters, growing, tree files, statistics, force fields, posing.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <filesystem>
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
#include "treekit/tree/forces.h"
#include "treekit/tree/pose.h"
#include "treekit/tree/species_params.h"
#include "treekit/tree/tree.h"
#include "treekit/tree/tree_io.h"
#include "treekit/tree/tree_stats.h"
#include "treekit/tree/validate.h"
#include "treekit/tree/weber_penn.h"

namespace treekit::python {
namespace {

static_assert(sizeof(ControlVertex) == 16, "a CV is 4 contiguous floats");
static_assert(sizeof(glm::vec3) == 12 && sizeof(glm::quat) == 16);

py::tuple vec3_tuple(glm::vec3 v) { return py::make_tuple(v.x, v.y, v.z); }

// The dtype of Tree.leaves: one record per treekit::Leaf, as it lies in memory.
py::dtype leaf_dtype() {
  return record_dtype({{"branch", "<u4", offsetof(Leaf, branch)},
                       {"u", "<f4", offsetof(Leaf, u)},
                       {"orientation", "(4,)<f4", offsetof(Leaf, orientation)},
                       {"scale", "<f4", offsetof(Leaf, scale)}},
                      sizeof(Leaf));
}

// A trunk for grow: a one-branch Tree, or the path of a tree file holding one (as
// `treekit grow --trunk` reads it).
Branch trunk_branch(const py::handle& trunk) {
  if (py::isinstance<Tree>(trunk)) {
    const Tree& tree = trunk.cast<const Tree&>();
    if (tree.branches.size() != 1)
      throw InvalidParameter("grow: trunk: a trunk tree must hold exactly one branch, this one has " +
                             std::to_string(tree.branches.size()));
    return tree.branches.front();
  }
  const auto path = to_path(trunk, "grow: trunk");
  const Tree tree = read_tree(path);
  if (tree.branches.size() != 1)
    throw FileError(path.string() + ": branches: a trunk file must hold exactly one branch, this one has " +
                    std::to_string(tree.branches.size()));
  return tree.branches.front();
}

py::dict stats_dict(const TreeStats& s, const Tree* tree) {
  py::dict d;
  if (tree) d["species"] = tree->style.species;
  d["branches"] = s.branches;
  d["cvs"] = s.cvs;
  d["leaves"] = s.leaves;
  d["stems"] = s.stems.size();
  d["height"] = s.height;
  d["trunk_base_radius"] = s.trunk_base_radius;
  py::dict bounds;
  bounds["min"] = py::make_tuple(s.bounds.min.x, s.bounds.min.y, s.bounds.min.z);
  bounds["max"] = py::make_tuple(s.bounds.max.x, s.bounds.max.y, s.bounds.max.z);
  d["bounds"] = bounds;
  d["binary_bytes"] = s.binary_bytes;
  d["quantized_bytes"] = s.quantized_bytes;
  py::list levels;
  for (std::size_t l = 0; l < s.levels.size(); ++l) {
    py::dict level;
    level["level"] = l;
    level["branches"] = s.levels[l].branches;
    level["cvs"] = s.levels[l].cvs;
    level["leaves"] = s.levels[l].leaves;
    level["total_length"] = s.levels[l].total_length;
    levels.append(level);
  }
  d["levels"] = levels;
  py::list stems;
  for (const StemStats& st : s.stems) {
    py::dict stem;
    stem["root"] = st.root;
    stem["branches"] = st.branches;
    stem["cvs"] = st.cvs;
    stem["leaves"] = st.leaves;
    stem["height"] = st.height;
    stem["base_radius"] = st.base_radius;
    stem["base"] = py::make_tuple(st.base.x, st.base.y, st.base.z);
    stems.append(stem);
  }
  d["per_stem"] = stems;
  return d;
}

}  // namespace

void init_tree(py::module_& m) {
  // ---- species -----------------------------------------------------------------------------
  py::class_<WeberPennParams>(m, "SpeciesParams",
                              "Weber & Penn species parameters (every parameter of the paper, per-level ones for "
                              "levels 0..3, and the leaf-instancing extras). Make one with SpeciesParams.bundled(), "
                              ".from_json(), .from_arbaro_xml() or .load(); edit a copy of to_json() for your own.")
      .def_static("bundled", &bundled_species_params, py::arg("name"),
                  "The preset compiled into the library under this name (see treekit.species()); raises "
                  "treekit.InvalidParameter naming the known ones for any other.")
      .def_static(
          "from_json",
          [](const std::string& text, const std::string& source) { return species_params_from_json(text, source); },
          py::arg("text"), py::arg("source") = "<memory>",
          "Parameters from JSON text {\"name\": ..., \"params\": {\"Shape\": 4, \"0Length\": 1, ...}}; absent ones "
          "keep their defaults. `source` names the text in error messages. Raises treekit.FileError for bad JSON or "
          "an unknown name, treekit.InvalidParameter for a value out of range.")
      .def_static(
          "from_arbaro_xml",
          [](const std::string& text, const std::string& source) {
            return species_params_from_arbaro_xml(text, source);
          },
          py::arg("text"), py::arg("source") = "<memory>", "Parameters from Arbaro XML text (<species><param .../>).")
      .def_static(
          "load",
          [](const std::filesystem::path& path, bool lenient) {
            SpeciesReadOptions options;
            options.lenient = lenient;
            options.warn = [](const std::string& message) { PyErr_WarnEx(PyExc_UserWarning, message.c_str(), 1); };
            return load_species_params(path, options);
          },
          py::arg("path"), py::arg("lenient") = false,
          "Parameters from a .json or Arbaro .xml file (by extension); errors name the file. An unknown "
          "parameter name is an error naming the closest valid one, or with lenient=True a UserWarning.")
      .def("to_json", &species_params_to_json, "Every parameter as JSON, in the layout from_json reads.")
      .def_readonly("name", &WeberPennParams::name, "Species name (informational).")
      .def_readonly("shape", &WeberPennParams::shape, "Shape 0..8.")
      .def_readonly("levels", &WeberPennParams::levels, "Levels: the recursion depth grow() uses by default.")
      .def_readonly("scale", &WeberPennParams::scale, "Scale: tree size, metres.")
      .def_readonly("leaves", &WeberPennParams::leaves, "Leaves per leaf-bearing stem.")
      .def(py::self == py::self, "Equal when every parameter is.")
      .def(
          "__repr__", [](const WeberPennParams& p) { return "<treekit.SpeciesParams '" + p.name + "'>"; },
          "A short description for the console.");

  m.def("species", &bundled_species,
        "Names of the species presets compiled into the library, sorted (as `treekit species` lists them).");

  // ---- trees ----------------------------------------------------------------------------------
  py::class_<TreeStyle>(m, "TreeStyle", "Species-level appearance carried with a tree for meshing and rendering.")
      .def_readonly("species", &TreeStyle::species, "Preset or params name, informational.")
      .def_property_readonly(
          "leaf_shape", [](const TreeStyle& s) { return leaf_shape_name(s.leaf_shape); },
          "Leaf prototype: 'quad', 'blade' or 'custom'.")
      .def_readonly("leaf_aspect", &TreeStyle::leaf_aspect, "Leaf width / length.")
      .def_property_readonly(
          "bark_color", [](const TreeStyle& s) { return vec3_tuple(s.bark_color); },
          "Bark colour (r, g, b), sRGB 0..1.")
      .def_property_readonly(
          "leaf_color", [](const TreeStyle& s) { return vec3_tuple(s.leaf_color); },
          "Leaf colour (r, g, b), sRGB 0..1.");

  py::class_<Branch>(m, "Branch",
                     "One branch: a curve of control vertices (x, y, z, radius), starting at parent_u on its parent "
                     "(a trunk has parent -1). Belongs to its Tree and keeps it alive.")
      .def_readonly("id", &Branch::id, "Stable id (across posing and file round trips).")
      .def_readonly("parent", &Branch::parent, "The parent's id, -1 for a trunk.")
      .def_readonly("parent_u", &Branch::parent_u, "Curve parameter on the parent where this branch starts.")
      .def_property_readonly(
          "level", [](const Branch& b) { return int(b.level); }, "0 trunk, 1 its branches, ...")
      .def_readonly("continues_parent", &Branch::continues_parent,
                    "True when the branch continues its parent end to end (a split, a clone).")
      .def_property_readonly(
          "lobes", [](const Branch& b) { return int(b.lobes); }, "Lobes around the curve.")
      .def_readonly("lobe_depth", &Branch::lobe_depth, "Relative depth of the lobes.")
      .def_property_readonly(
          "cvs",
          [](py::object self) {
            const Branch& b = self.cast<const Branch&>();
            return rows_view<float>(self, b.cvs.data(), b.cvs.size(), 4, sizeof(ControlVertex));
          },
          "Control vertices as a read-only float32 array (n, 4): x, y, z, radius (a view, no copy).")
      .def_property_readonly(
          "positions",
          [](py::object self) {
            const Branch& b = self.cast<const Branch&>();
            return rows_view<float>(self, b.cvs.data(), b.cvs.size(), 3, sizeof(ControlVertex));
          },
          "CV positions as a read-only float32 array (n, 3) (a strided view of cvs).")
      .def_property_readonly(
          "radii",
          [](py::object self) {
            const Branch& b = self.cast<const Branch&>();
            return column_view<float>(self, b.cvs.empty() ? nullptr : &b.cvs.front().radius, b.cvs.size(),
                                      sizeof(ControlVertex));
          },
          "CV radii as a read-only float32 array (n,) (a strided view of cvs).")
      .def(
          "__repr__",
          [](const Branch& b) {
            return "<treekit.Branch id " + std::to_string(b.id) + ", level " + std::to_string(int(b.level)) + ", " +
                   std::to_string(b.cvs.size()) + " CVs>";
          },
          "A short description for the console.");

  py::class_<LevelStats>(m, "LevelStats", "Figures of one level of a tree.")
      .def_readonly("branches", &LevelStats::branches, "Branches on this level.")
      .def_readonly("cvs", &LevelStats::cvs, "Their control vertices.")
      .def_readonly("leaves", &LevelStats::leaves, "Leaves whose branch is on this level.")
      .def_readonly("total_length", &LevelStats::total_length, "Sum of the curves' arc lengths, metres.");

  py::class_<StemStats>(m, "StemStats", "Figures of one stem of a tree: a root and everything hanging from it.")
      .def_readonly("root", &StemStats::root, "Id of the stem's root branch.")
      .def_readonly("branches", &StemStats::branches, "Branches of the stem, its root included.")
      .def_readonly("cvs", &StemStats::cvs, "Their control vertices.")
      .def_readonly("leaves", &StemStats::leaves, "Leaves on the stem's branches.")
      .def_readonly("height", &StemStats::height, "Highest CV of the stem above its root's first CV, metres.")
      .def_readonly("base_radius", &StemStats::base_radius, "Radius of the root's first CV, metres.")
      .def_property_readonly(
          "base", [](const StemStats& s) { return vec3_tuple(s.base); }, "(x, y, z) of the root's first CV, metres.");

  py::class_<TreeStats>(m, "TreeStats", "Summary figures of a tree, as `treekit info` reports them.")
      .def_readonly("levels", &TreeStats::levels, "A LevelStats per level (index = level).")
      .def_readonly("stems", &TreeStats::stems,
                    "A StemStats per stem (level-0 root), roots in storage order: one for a tree on one trunk, "
                    "several for a clump.")
      .def_readonly("branches", &TreeStats::branches, "Branch count.")
      .def_readonly("cvs", &TreeStats::cvs, "Control vertex count.")
      .def_readonly("leaves", &TreeStats::leaves, "Leaf count.")
      .def_readonly("height", &TreeStats::height, "Highest CV above the lowest trunk base, metres.")
      .def_readonly("trunk_base_radius", &TreeStats::trunk_base_radius, "Radius of the first CV of the first trunk.")
      .def_property_readonly(
          "bounds",
          [](const TreeStats& s) { return py::make_tuple(vec3_tuple(s.bounds.min), vec3_tuple(s.bounds.max)); },
          "((xmin, ymin, zmin), (xmax, ymax, zmax)): CV bounds inflated by the radii, metres.")
      .def_readonly("binary_bytes", &TreeStats::binary_bytes, "Size as a .tree file.")
      .def_readonly("quantized_bytes", &TreeStats::quantized_bytes,
                    "Size as a quantised .tree file (0 when it cannot be quantised).")
      .def(
          "to_dict", [](const TreeStats& s) { return stats_dict(s, nullptr); },
          "The figures under the keys of `treekit info --json` (without the file's name, size and species).");

  py::class_<Tree, std::shared_ptr<Tree>>(
      m, "Tree",
      "A tree: branches (curves of control vertices) and leaf instances, with its style. Immutable from Python; "
      "every Tree is valid (grown, read and validated, or posed). Make one with grow(), read_tree() or "
      "Tree.from_json().")
      .def_static(
          "from_json",
          [](const std::string& text, const std::string& source) {
            Tree tree = tree_from_json(text, source);
            validate(tree, source);
            return tree;
          },
          py::arg("text"), py::arg("source") = "<memory>",
          "A tree from .tree.json text, validated; `source` names the text in error messages "
          "(treekit.FileError, treekit.InvalidTree).")
      .def("to_json", &tree_to_json, "The tree as .tree.json text (lossless).")
      .def_property_readonly(
          "branch_count", [](const Tree& t) { return t.branches.size(); }, "Number of branches.")
      .def_property_readonly(
          "leaf_count", [](const Tree& t) { return t.leaves.size(); }, "Number of leaves.")
      .def_property_readonly("cv_count", &total_cvs, "Number of control vertices over all branches.")
      .def_property_readonly(
          "species", [](const Tree& t) { return t.style.species; }, "The species name the tree was grown from.")
      .def_property_readonly(
          "style", [](const Tree& t) { return t.style; }, "The tree's TreeStyle (a copy).")
      .def_property_readonly(
          "branches",
          [](py::object self) {
            const Tree& t = self.cast<const Tree&>();
            py::list out;
            for (const Branch& b : t.branches)
              out.append(py::cast(&b, py::return_value_policy::reference_internal, self));
            return out;
          },
          "The branches in storage order (parents before children for grown trees), each a Branch that keeps "
          "the tree alive.")
      .def(
          "branch",
          [](py::object self, py::ssize_t index) {
            const Tree& t = self.cast<const Tree&>();
            const auto n = static_cast<py::ssize_t>(t.branches.size());
            if (index < 0) index += n;
            if (index < 0 || index >= n) throw py::index_error("branch index out of range");
            return py::cast(&t.branches[std::size_t(index)], py::return_value_policy::reference_internal, self);
          },
          py::arg("index"), "The branch at this storage index (negative counts from the end).")
      .def("find_branch", &find_branch, py::arg("id"), "Storage index of the branch with this id, or -1.")
      .def_property_readonly(
          "leaves",
          [](py::object self) {
            const Tree& t = self.cast<const Tree&>();
            return records_view(self, leaf_dtype(), t.leaves.data(), t.leaves.size());
          },
          "Leaf instances as a read-only structured array (a view, no copy) with fields branch (uint32 id), "
          "u (float32), orientation (float32 x, y, z, w: the leaf frame in the branch frame) and scale (float32, "
          "blade length in metres).")
      .def(
          "bounds",
          [](const Tree& t) {
            const TreeBounds b = bounds(t);
            return py::make_tuple(vec3_tuple(b.min), vec3_tuple(b.max));
          },
          "((xmin, ymin, zmin), (xmax, ymax, zmax)) of the CVs, inflated by their radii.")
      .def("info", &compute_stats, "Summary figures (TreeStats), as `treekit info` reports them.")
      .def(py::self == py::self, "Equal when every branch, CV, leaf and style field is (bit for bit).")
      .def(
          "__repr__",
          [](const Tree& t) {
            return "<treekit.Tree '" + t.style.species + "': " + std::to_string(t.branches.size()) + " branches, " +
                   std::to_string(t.leaves.size()) + " leaves>";
          },
          "A short description for the console.");

  m.def("info", &compute_stats, py::arg("tree"),
        "Summary figures of a tree (TreeStats), as `treekit info` reports them.");

  m.def(
      "grow",
      [](const std::optional<std::string>& species, const py::object& params,
         const std::optional<std::string>& params_json, std::uint64_t seed, const std::optional<int>& levels,
         const py::object& trunk, bool leaves, bool prune, py::object progress) {
        const int given = int(species.has_value()) + int(!params.is_none()) + int(params_json.has_value());
        if (given != 1)
          throw InvalidParameter(
              "grow: give exactly one of species=NAME, params=FILE (or a SpeciesParams) or "
              "params_json=TEXT");
        WeberPennParams p;
        if (species) {
          p = bundled_species_params(*species);
        } else if (params_json) {
          p = species_params_from_json(*params_json, "params_json");
        } else if (py::isinstance<WeberPennParams>(params)) {
          p = params.cast<WeberPennParams>();
        } else {
          p = load_species_params(to_path(params, "grow: params"));
        }
        std::unique_ptr<Branch> trunk_copy;
        if (!trunk.is_none()) trunk_copy = std::make_unique<Branch>(trunk_branch(trunk));
        LongCall call(std::move(progress));
        GrowOptions options;
        options.seed = seed;
        options.levels = levels.value_or(-1);
        options.trunk = trunk_copy.get();
        options.leaves = leaves;
        options.prune = prune;
        options.progress = call.progress();
        return call.run([&] { return grow_tree(p, options); });
      },
      py::arg("species") = py::none(), py::kw_only(), py::arg("params") = py::none(),
      py::arg("params_json") = py::none(), py::arg("seed") = GrowOptions{}.seed, py::arg("levels") = py::none(),
      py::arg("trunk") = py::none(), py::arg("leaves") = GrowOptions{}.leaves, py::arg("prune") = GrowOptions{}.prune,
      py::arg("progress") = py::none(),
      "Grow a Weber & Penn tree, as `treekit grow` does. Give exactly one of: species (a bundled preset name, see "
      "species()), params (a .json or Arbaro .xml file, or a SpeciesParams) or params_json (JSON text in the "
      "layout of `treekit species --show`). seed: same seed, same tree. levels: recursion depth 1..9 (None: the "
      "species' Levels). trunk: a hand-modelled trunk, a Tree with one branch or the path of a tree file holding "
      "one. leaves=False grows none; prune=False ignores PruneRatio. progress: None or a callable "
      "(stage, fraction); if it raises, growing stops and its exception propagates. Runs without the GIL; Ctrl-C "
      "raises treekit.Cancelled.");

  m.def("read_tree", &read_tree, py::arg("path"),
        "Read a .tree (binary) or .tree.json file and validate it; errors (treekit.FileError, treekit.InvalidTree) "
        "name the file and the field.");
  m.def(
      "write_tree",
      [](const Tree& tree, const std::filesystem::path& path, bool quantize) {
        TreeWriteOptions options;
        options.quantize = quantize;
        write_tree(tree, path, options);
      },
      py::arg("tree"), py::arg("path"), py::kw_only(), py::arg("quantize") = TreeWriteOptions{}.quantize,
      "Write a tree atomically (temporary file, then rename): .tree.json or .json as text, anything else as "
      "binary .tree. quantize=True stores 16-bit CVs (binary only).");

  // ---- forces and posing --------------------------------------------------------------------
  py::class_<ForceField, std::shared_ptr<ForceField>>(
      m, "Forces",
      "A force field (docs/forces.md): wind with gusts, turbulence and sway, keyed forces and moving colliders. "
      "Make one with read_forces() or forces_from_json().")
      .def_property_readonly(
          "wind_direction", [](const ForceField& f) { return vec3_tuple(f.wind.direction); },
          "Unit direction of the mean wind.")
      .def_property_readonly(
          "wind_speed", [](const ForceField& f) { return f.wind.speed; }, "Mean wind speed, m/s.")
      .def_readonly("loop_period", &ForceField::loop_period, "> 0: everything repeats with this period, seconds.")
      .def_readonly("seed", &ForceField::seed, "Seed of the noise.")
      .def_property_readonly(
          "keyed_force_count", [](const ForceField& f) { return f.keyed.size(); }, "Number of keyed forces.")
      .def_property_readonly(
          "collider_count", [](const ForceField& f) { return f.colliders.size(); }, "Number of moving colliders.")
      .def(
          "wind_velocity",
          [](const ForceField& f, std::tuple<float, float, float> point, double time) {
            const glm::vec3 p{std::get<0>(point), std::get<1>(point), std::get<2>(point)};
            return vec3_tuple(wind_velocity(f, p, time));
          },
          py::arg("point"), py::arg("time"), "Wind velocity (m/s) at a world point (x, y, z) and time (s).");

  m.def(
      "forces_from_json",
      [](const std::string& text, const std::string& source) { return forces_from_json(text, source); },
      py::arg("text"), py::arg("source") = "<memory>",
      "A force field from JSON text; raises treekit.FileError \"<source>: <field>: <problem>\".");
  m.def("read_forces", &read_forces, py::arg("path"),
        "A force field from a JSON file; errors name the file and the field.");

  m.def(
      "pose",
      [](const Tree& tree, const ForceField& forces, double time, bool accumulate) {
        if (!std::isfinite(time)) throw InvalidParameter("pose: time: not a finite number");
        PoseOptions options;
        options.accumulate = accumulate;
        py::gil_scoped_release release;
        return pose(tree, forces, time, options).posed;
      },
      py::arg("tree"), py::arg("forces"), py::arg("time"), py::kw_only(),
      py::arg("accumulate") = PoseOptions{}.accumulate,
      "The tree posed in the force field at `time` seconds, as `treekit pose --forces F --time T` writes it: the "
      "same branches, ids, radii and leaves, every CV moved, every segment length kept. accumulate=False is "
      "--no-accumulate (children follow their attachment point only). A pure function of its inputs; runs "
      "without the GIL.");
}

}  // namespace treekit::python
