// treekit::meshops: the closed-manifold, intersection-free checks of a mesh.

#include <cstddef>
#include <memory>
#include <string>
#include <utility>

#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "common.h"
#include "treekit/meshops/mesh_check.h"

namespace treekit::python {

void init_meshops(py::module_& m) {
  py::class_<ComponentReport>(m, "ComponentReport",
                              "The checks of one connected component (triangles connected through shared vertices).")
      .def_readonly("index", &ComponentReport::index, "Index of the component.")
      .def_readonly("vertices", &ComponentReport::vertices, "Vertices it uses.")
      .def_readonly("edges", &ComponentReport::edges, "Its edges.")
      .def_readonly("triangles", &ComponentReport::triangles, "Its triangles.")
      .def_readonly("boundary_edges", &ComponentReport::boundary_edges, "Edges with one triangle.")
      .def_readonly("non_manifold_edges", &ComponentReport::non_manifold_edges, "Edges with more than two triangles.")
      .def_readonly("non_manifold_vertices", &ComponentReport::non_manifold_vertices,
                    "Vertices whose triangles form more than one fan.")
      .def_readonly("inconsistent_edges", &ComponentReport::inconsistent_edges,
                    "Edges traversed in the same direction by both their triangles.")
      .def_readonly("self_intersections", &ComponentReport::self_intersections,
                    "Intersecting triangle pairs (counted up to the limit).")
      .def_readonly("degenerate_triangles", &ComponentReport::degenerate_triangles,
                    "Triangles with a repeated index or collinear corners.")
      .def_readonly("closed", &ComponentReport::closed, "Every edge has two triangles.")
      .def_readonly("edge_manifold", &ComponentReport::edge_manifold, "No edge has more than two triangles.")
      .def_readonly("vertex_manifold", &ComponentReport::vertex_manifold,
                    "The triangles around every vertex form one fan.")
      .def_readonly("consistently_oriented", &ComponentReport::consistently_oriented,
                    "Neighbouring triangles traverse their shared edge in opposite directions.")
      .def_readonly("outward_oriented", &ComponentReport::outward_oriented,
                    "Closed, consistent and of positive signed volume.")
      .def_readonly("euler_characteristic", &ComponentReport::euler_characteristic, "V - E + F.")
      .def_readonly("genus", &ComponentReport::genus, "(2 - chi) / 2 when closed and manifold, else -1.")
      .def_readonly("volume", &ComponentReport::volume, "Signed volume, m^3 (positive when outward).")
      .def_property_readonly(
          "triangle_indices",
          [](py::object self) { return vector_view(self, self.cast<const ComponentReport&>().triangle_indices); },
          "Indices of its triangles in the checked mesh, a read-only uint32 view.")
      .def_readonly("problems", &ComponentReport::problems, "One short reason per failed check.")
      .def("passed", &ComponentReport::passed, "True when every check of the component holds.");

  py::class_<MeshCheckReport>(m, "MeshCheckReport",
                              "What check_mesh() found: counts, per-component reports, volume and triangle-quality "
                              "figures. to_json() gives the JSON of `treekit check --json`.")
      .def("passed", &MeshCheckReport::passed, "True when the mesh has triangles and every component passed.")
      .def_readonly("vertices", &MeshCheckReport::vertices, "Vertex count.")
      .def_readonly("triangles", &MeshCheckReport::triangles, "Triangle count (bark only for MeshParts).")
      .def_readonly("isolated_vertices", &MeshCheckReport::isolated_vertices, "Vertices no triangle uses.")
      .def_property_readonly(
          "component_count", [](const MeshCheckReport& r) { return r.components.size(); }, "Connected components.")
      .def_property_readonly("failed_components", &MeshCheckReport::failed_components, "Components that failed.")
      .def_property_readonly(
          "components",
          [](py::object self) {
            const MeshCheckReport& r = self.cast<const MeshCheckReport&>();
            py::list out;
            for (const ComponentReport& c : r.components)
              out.append(py::cast(&c, py::return_value_policy::reference_internal, self));
            return out;
          },
          "A ComponentReport per component (each keeps the report alive).")
      .def_readonly("volume", &MeshCheckReport::volume, "Sum of the components' signed volumes, m^3.")
      .def_readonly("self_intersections_checked", &MeshCheckReport::self_intersections_checked,
                    "Whether the self-intersection test ran.")
      .def_readonly("min_angle_min", &MeshCheckReport::min_angle_min, "Smallest triangle angle, degrees.")
      .def_readonly("min_angle_mean", &MeshCheckReport::min_angle_mean,
                    "Mean of the triangles' smallest angles, degrees.")
      .def_readonly("min_angle_histogram", &MeshCheckReport::min_angle_histogram,
                    "Triangles per bin of their smallest angle, 0..60 degrees.")
      .def_readonly("dihedral_mean", &MeshCheckReport::dihedral_mean, "Mean dihedral angle, degrees (0 = flat).")
      .def_readonly("dihedral_p99", &MeshCheckReport::dihedral_p99, "99th percentile dihedral angle, degrees.")
      .def_readonly("dihedral_max", &MeshCheckReport::dihedral_max, "Largest dihedral angle, degrees.")
      .def_readonly("leaf_triangles", &MeshCheckReport::leaf_triangles, "Leaf-card triangles set apart (MeshParts).")
      .def_readonly("leaf_cards", &MeshCheckReport::leaf_cards, "Leaf cards set apart (MeshParts).")
      .def(
          "to_json", [](const MeshCheckReport& r) { return to_json(r); },
          "The report as the JSON of `treekit check --json` (keys documented in treekit/meshops/mesh_check.h).")
      .def(
          "to_text", [](const MeshCheckReport& r) { return to_text(r); },
          "A few lines for people: counts, then each failed component's problems.")
      .def(
          "__str__", [](const MeshCheckReport& r) { return to_text(r); }, "The report as text, as to_text() gives it.")
      .def(
          "__repr__",
          [](const MeshCheckReport& r) {
            return std::string("<treekit.MeshCheckReport ") + (r.passed() ? "passed" : "failed") + ", " +
                   std::to_string(r.components.size()) + " components>";
          },
          "A short description for the console.");

  m.def(
      "check_mesh",
      [](const py::object& mesh, bool self_intersections, std::size_t max_intersections_counted,
         float histogram_bin_degrees, std::size_t max_components_listed, py::object progress) {
        LongCall call(std::move(progress));
        MeshCheckOptions options;
        options.check_self_intersections = self_intersections;
        options.max_intersections_counted = max_intersections_counted;
        options.histogram_bin_degrees = histogram_bin_degrees;
        options.max_components_listed = max_components_listed;
        options.progress = call.progress();
        if (py::isinstance<MeshPartsObject>(mesh)) {
          const MeshParts& parts = mesh.cast<const MeshPartsObject&>().parts;
          return call.run([&] { return check_mesh_parts(parts, options); });
        }
        const MeshSource source = mesh_source(mesh, "check_mesh: mesh");
        return call.run([&] { return check_mesh(*source.mesh, options); });
      },
      py::arg("mesh"), py::kw_only(), py::arg("self_intersections") = MeshCheckOptions{}.check_self_intersections,
      py::arg("max_intersections_counted") = MeshCheckOptions{}.max_intersections_counted,
      py::arg("histogram_bin_degrees") = MeshCheckOptions{}.histogram_bin_degrees,
      py::arg("max_components_listed") = MeshCheckOptions{}.max_components_listed, py::arg("progress") = py::none(),
      "Check, per connected component and with exact predicates, that a mesh is closed, edge- and vertex-manifold, "
      "consistently and outward oriented, free of self-intersections and degenerate triangles (MeshCheckReport), "
      "as `treekit check` does. mesh: a Mesh, TubeMesh, HeroMesh, or MeshParts (its leaf cards are counted, not "
      "checked). self_intersections=False skips the intersection test (--no-intersections). progress: None or a "
      "callable (stage, fraction). Runs without the GIL; Ctrl-C raises treekit.Cancelled.");
}

}  // namespace treekit::python
