#pragma once
// Shared by the binding sources: NumPy views of C++ storage, checked NumPy inputs, the
// objects that several libraries' bindings pass to one another, and long calls that run
// without the GIL and stop on Ctrl-C.

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <filesystem>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <glm/vec3.hpp>

#include "treekit/fillet/hero_mesh.h"
#include "treekit/mesh/leaves.h"
#include "treekit/mesh/mesh.h"
#include "treekit/mesh/mesh_io.h"
#include "treekit/mesh/tubes.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/progress.h"
#include "treekit/tree/tree.h"

namespace treekit::python {

namespace py = pybind11;

// One init function per library's bindings (module.cpp calls them in layer order).
void init_errors(py::module_& m);
void init_tree(py::module_& m);
void init_mesh(py::module_& m);
void init_meshops(py::module_& m);
void init_fillet(py::module_& m);
void init_skin(py::module_& m);

// ---- NumPy views ------------------------------------------------------------------------

// A read-only NumPy array of Scalars over `data` (strides in bytes) whose base object is
// `owner`: the array keeps the C++ object that owns the memory alive and copies nothing.
// Read-only because the C++ objects are checked when they are made (a tree is validated, a
// mesh's indices are in range); a caller edits a copy and makes a new object from it.
// With no data (an empty vector) NumPy gets a fresh empty array.
template <class Scalar>
py::array view(py::handle owner, const void* data, std::vector<py::ssize_t> shape, std::vector<py::ssize_t> strides) {
  py::array a(py::dtype::of<Scalar>(), std::move(shape), std::move(strides), data, owner);
  a.attr("flags").attr("writeable") = false;
  return a;
}

// (n, k) rows of k Scalars each, `row_bytes` apart.
template <class Scalar>
py::array rows_view(py::handle owner, const void* data, std::size_t n, std::size_t k, std::size_t row_bytes) {
  return view<Scalar>(owner, data, {static_cast<py::ssize_t>(n), static_cast<py::ssize_t>(k)},
                      {static_cast<py::ssize_t>(row_bytes), static_cast<py::ssize_t>(sizeof(Scalar))});
}

// (n,) Scalars, `stride` bytes apart.
template <class Scalar>
py::array column_view(py::handle owner, const void* data, std::size_t n, std::size_t stride = sizeof(Scalar)) {
  return view<Scalar>(owner, data, {static_cast<py::ssize_t>(n)}, {static_cast<py::ssize_t>(stride)});
}

// A read-only view of a whole vector of scalars.
template <class Scalar>
py::array vector_view(py::handle owner, const std::vector<Scalar>& v) {
  return column_view<Scalar>(owner, v.data(), v.size());
}

// A NumPy structured dtype from (name, format, offset) fields and the record size.
struct Field {
  const char* name;
  const char* format;  // NumPy format string, e.g. "<f4" or "(3,)<f4"
  std::size_t offset;
};
py::dtype record_dtype(const std::vector<Field>& fields, std::size_t itemsize);

// A read-only structured array over `n` records of `dtype` at `data`.
py::array records_view(py::handle owner, const py::dtype& dtype, const void* data, std::size_t n);

// A number as error messages print it ("%.6g": floats read back as given).
std::string number_text(double value);

// A str or os.PathLike as a path; TypeError naming `what` for anything else.
std::filesystem::path to_path(const py::handle& object, const char* what);

// ---- NumPy inputs -----------------------------------------------------------------------

// The rows of a (n, k) array of exactly `dtype_name` ("float32", "uint32"), copied into
// `out` as n * k scalars; throws ValueError naming `what` for another dtype or shape.
void read_rows(const py::handle& array, const char* what, const char* dtype_name, int k, std::vector<float>& out);
void read_rows(const py::handle& array, const char* what, const char* dtype_name, int k,
               std::vector<std::uint32_t>& out);

// A Mesh from NumPy arrays (copied: a Mesh owns its vectors), checked: positions and
// normals float32 (N, 3), uvs float32 (N, 2), triangles uint32 (M, 3) indexing positions,
// every number finite.
Mesh mesh_from_arrays(const py::handle& positions, const py::handle& triangles, const py::handle& normals,
                      const py::handle& uvs);

// ---- objects shared between libraries -----------------------------------------------------

// make_tubes' result, with what the command line writes and binds along with it.
struct TubeMeshObject {
  TubeMesh tubes;
  VertexHolders holders;  // per vertex: the id of the branch whose tube it is
  glm::vec3 bark_color{0.36f, 0.27f, 0.20f};
};

// Leaves to write with a mesh: instances of one prototype, or merged into geometry.
struct LeavesObject {
  Mesh prototype;
  std::vector<LeafInstance> instances;
  LeafLayout glb = LeafLayout::Both;  // how a GLB holds them (mesh_io.h)
  glm::vec3 leaf_color{0.26f, 0.45f, 0.16f};
};

// make_hero_mesh's result: the hero surface, the twig tubes, and both together as the
// fillet command writes them (twigs without UVs, appended), with their vertex holders.
struct HeroMeshObject {
  Mesh hero;
  Mesh twigs;
  std::vector<std::uint32_t> twig_branch;
  HeroMeshSummary summary;
  Mesh combined;
  VertexHolders holders;  // of `combined`
  glm::vec3 bark_color{0.36f, 0.27f, 0.20f};
};

// read_mesh_parts' result.
struct MeshPartsObject {
  MeshParts parts;
};

// A member of an object held by shared_ptr, as a shared_ptr that keeps the whole object
// alive (so a Python Mesh of a TubeMesh's mesh shares its memory and its lifetime).
template <class Member, class Owner>
std::shared_ptr<Member> member_ptr(const std::shared_ptr<Owner>& owner, Member& member) {
  return std::shared_ptr<Member>(owner, &member);
}

// Whatever can stand for a bark mesh: treekit.Mesh, TubeMesh, HeroMesh or MeshParts.
struct MeshSource {
  const Mesh* mesh = nullptr;
  const VertexHolders* holders = nullptr;             // may be empty
  const std::vector<std::uint32_t>* poles = nullptr;  // tube UV poles, or nullptr
  glm::vec3 bark_color{0.36f, 0.27f, 0.20f};
  std::string description = "mesh";
  py::object keep;  // the Python object that owns *mesh
};
// Throws TypeError naming `what` for anything else.
MeshSource mesh_source(const py::handle& object, const char* what);

// ---- long calls ---------------------------------------------------------------------------

// Progress and cancellation for one long call made from Python. `callback` (None or a
// callable taking (stage: str, fraction: float)) is called with the GIL held, from whatever
// thread the C++ work reports on; if it raises, the work is cancelled and that exception is
// raised again once the work has stopped. On the main thread, while Python's default SIGINT
// handler is in place, Ctrl-C during the call cancels it (treekit.Cancelled, a
// KeyboardInterrupt) instead of waiting for it to end.
class LongCall {
 public:
  explicit LongCall(py::object callback);
  ~LongCall();
  LongCall(const LongCall&) = delete;
  LongCall& operator=(const LongCall&) = delete;

  const Progress* progress() const { return &progress_; }

  // Runs `work` without the GIL. A Cancelled thrown because the callback raised re-raises
  // the callback's exception.
  template <class F>
  auto run(F&& work) {
    try {
      py::gil_scoped_release release;
      return work();
    } catch (const Cancelled&) {
      restore_signal_handler();
      if (callback_error_) std::rethrow_exception(callback_error_);
      interrupt_consumed_ = true;  // raised as treekit.Cancelled
      throw;
    }
  }

  // What the SIGINT handler sets (lock-free atomics: async-signal-safe).
  struct Flags {
    std::atomic<bool> cancel{false};
    std::atomic<bool> interrupted{false};
  };

 private:
  void restore_signal_handler();

  py::object callback_;
  Flags flags_;
  std::exception_ptr callback_error_;
  Progress progress_;
  bool handler_installed_ = false;
  bool interrupt_consumed_ = false;
  struct SavedHandler;
  std::unique_ptr<SavedHandler> saved_;
  Flags* previous_flags_ = nullptr;
};

}  // namespace treekit::python
