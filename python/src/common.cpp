#include "common.h"

#include <signal.h>
#include <cmath>
#include <cstdio>
#include <string_view>

#include <pybind11/stl/filesystem.h>

namespace treekit::python {

// ---- NumPy views ------------------------------------------------------------------------

py::dtype record_dtype(const std::vector<Field>& fields, std::size_t itemsize) {
  py::list names, formats, offsets;
  for (const Field& f : fields) {
    names.append(f.name);
    formats.append(f.format);
    offsets.append(f.offset);
  }
  py::dict spec;
  spec["names"] = names;
  spec["formats"] = formats;
  spec["offsets"] = offsets;
  spec["itemsize"] = itemsize;
  return py::dtype::from_args(spec);
}

py::array records_view(py::handle owner, const py::dtype& dtype, const void* data, std::size_t n) {
  py::array a(dtype, {static_cast<py::ssize_t>(n)}, {static_cast<py::ssize_t>(dtype.itemsize())}, data, owner);
  a.attr("flags").attr("writeable") = false;
  return a;
}

std::string number_text(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%.6g", value);
  return text;
}

std::filesystem::path to_path(const py::handle& object, const char* what) {
  try {
    return object.cast<std::filesystem::path>();
  } catch (const py::cast_error&) {
    throw py::type_error(std::string(what) + ": expected a path (str or os.PathLike), got " +
                         py::str(py::type::handle_of(object).attr("__name__")).cast<std::string>());
  }
}

// ---- NumPy inputs -----------------------------------------------------------------------

namespace {

std::string describe(const py::handle& object) {
  if (py::isinstance<py::array>(object)) {
    const auto a = py::reinterpret_borrow<py::array>(object);
    std::string shape = "(";
    for (py::ssize_t i = 0; i < a.ndim(); ++i) shape += (i ? ", " : "") + std::to_string(a.shape(i));
    shape += a.ndim() == 1 ? ",)" : ")";
    return py::str(a.dtype()).cast<std::string>() + " array of shape " + shape;
  }
  return py::str(py::type::handle_of(object).attr("__name__")).cast<std::string>();
}

template <class T>
void read_rows_as(const py::handle& object, const char* what, const char* dtype_name, int k, std::vector<T>& out) {
  const std::string expected = std::string("a NumPy ") + dtype_name + " array of shape (N, " + std::to_string(k) + ")";
  if (!py::isinstance<py::array>(object))
    throw py::value_error(std::string(what) + ": expected " + expected + ", got " + describe(object));
  const auto a = py::reinterpret_borrow<py::array>(object);
  if (py::str(a.dtype()).cast<std::string>() != dtype_name || a.ndim() != 2 || a.shape(1) != k)
    throw py::value_error(std::string(what) + ": expected " + expected + ", got " + describe(object) +
                          (py::str(a.dtype()).cast<std::string>() != dtype_name
                               ? std::string(" (convert with .astype(numpy.") + dtype_name + "))"
                               : std::string()));
  const auto typed = py::array_t<T>::ensure(a);  // same dtype: no copy, strides kept
  const auto r = typed.template unchecked<2>();
  out.clear();
  out.reserve(static_cast<std::size_t>(r.shape(0)) * static_cast<std::size_t>(k));
  for (py::ssize_t i = 0; i < r.shape(0); ++i)
    for (py::ssize_t j = 0; j < k; ++j) out.push_back(r(i, j));
  if constexpr (std::is_floating_point_v<T>) {
    for (std::size_t i = 0; i < out.size(); ++i)
      if (!std::isfinite(out[i]))
        throw py::value_error(std::string(what) + ": row " + std::to_string(i / std::size_t(k)) +
                              " holds a number that is not finite");
  }
}

}  // namespace

void read_rows(const py::handle& array, const char* what, const char* dtype_name, int k, std::vector<float>& out) {
  read_rows_as(array, what, dtype_name, k, out);
}

void read_rows(const py::handle& array, const char* what, const char* dtype_name, int k,
               std::vector<std::uint32_t>& out) {
  read_rows_as(array, what, dtype_name, k, out);
}

Mesh mesh_from_arrays(const py::handle& positions, const py::handle& triangles, const py::handle& normals,
                      const py::handle& uvs) {
  Mesh mesh;
  std::vector<float> p;
  read_rows(positions, "positions", "float32", 3, p);
  mesh.positions.resize(p.size() / 3);
  for (std::size_t i = 0; i < mesh.positions.size(); ++i) mesh.positions[i] = {p[3 * i], p[3 * i + 1], p[3 * i + 2]};
  std::vector<std::uint32_t> t;
  read_rows(triangles, "triangles", "uint32", 3, t);
  mesh.triangles.resize(t.size() / 3);
  for (std::size_t i = 0; i < mesh.triangles.size(); ++i) {
    mesh.triangles[i] = {t[3 * i], t[3 * i + 1], t[3 * i + 2]};
    for (int c = 0; c < 3; ++c)
      if (mesh.triangles[i][c] >= mesh.positions.size())
        throw py::value_error("triangles: row " + std::to_string(i) + " indexes vertex " +
                              std::to_string(mesh.triangles[i][c]) + ", past the " +
                              std::to_string(mesh.positions.size()) + " positions");
  }
  if (!normals.is_none()) {
    std::vector<float> n;
    read_rows(normals, "normals", "float32", 3, n);
    if (n.size() != p.size())
      throw py::value_error("normals: " + std::to_string(n.size() / 3) + " rows for " +
                            std::to_string(mesh.positions.size()) + " positions (one normal per position)");
    mesh.normals.resize(n.size() / 3);
    for (std::size_t i = 0; i < mesh.normals.size(); ++i) mesh.normals[i] = {n[3 * i], n[3 * i + 1], n[3 * i + 2]};
  }
  if (!uvs.is_none()) {
    std::vector<float> u;
    read_rows(uvs, "uvs", "float32", 2, u);
    if (u.size() / 2 != mesh.positions.size())
      throw py::value_error("uvs: " + std::to_string(u.size() / 2) + " rows for " +
                            std::to_string(mesh.positions.size()) + " positions (one UV per position)");
    mesh.uvs.resize(u.size() / 2);
    for (std::size_t i = 0; i < mesh.uvs.size(); ++i) mesh.uvs[i] = {u[2 * i], u[2 * i + 1]};
  }
  return mesh;
}

// ---- objects shared between libraries -----------------------------------------------------

MeshSource mesh_source(const py::handle& object, const char* what) {
  MeshSource s;
  s.keep = py::reinterpret_borrow<py::object>(object);
  if (py::isinstance<Mesh>(object)) {
    s.mesh = object.cast<Mesh*>();
  } else if (py::isinstance<TubeMeshObject>(object)) {
    auto* t = object.cast<TubeMeshObject*>();
    s.mesh = &t->tubes.mesh;
    s.holders = &t->holders;
    s.poles = &t->tubes.poles;
    s.bark_color = t->bark_color;
    s.description = "tube mesh";
  } else if (py::isinstance<HeroMeshObject>(object)) {
    auto* h = object.cast<HeroMeshObject*>();
    s.mesh = &h->combined;
    s.holders = &h->holders;
    s.bark_color = h->bark_color;
    s.description = h->twigs.empty() ? "hero mesh" : "hero mesh with twig tubes";
  } else if (py::isinstance<MeshPartsObject>(object)) {
    auto* p = object.cast<MeshPartsObject*>();
    s.mesh = &p->parts.bark;
    s.holders = &p->parts.bark_holders;
  } else {
    throw py::type_error(std::string(what) + ": expected a treekit.Mesh, TubeMesh, HeroMesh or MeshParts, got " +
                         describe(object));
  }
  return s;
}

// ---- long calls ---------------------------------------------------------------------------

namespace {

// The flags of the innermost long call that took over SIGINT.
std::atomic<LongCall::Flags*> g_sigint_flags{nullptr};
static_assert(std::atomic<LongCall::Flags*>::is_always_lock_free);
static_assert(std::atomic<bool>::is_always_lock_free);

extern "C" void on_sigint(int) {
  if (LongCall::Flags* f = g_sigint_flags.load()) {
    f->interrupted.store(true);
    f->cancel.store(true);
  }
}

// True on Python's main thread while SIGINT is handled by Python's default handler (so
// Ctrl-C would raise KeyboardInterrupt): only then may a call take the signal over.
bool may_take_sigint() {
  const py::module_ threading = py::module_::import("threading");
  if (!threading.attr("current_thread")().is(threading.attr("main_thread")())) return false;
  const py::module_ signal = py::module_::import("signal");
  return signal.attr("getsignal")(signal.attr("SIGINT")).is(signal.attr("default_int_handler"));
}

}  // namespace

struct LongCall::SavedHandler {
  struct sigaction action;
};

LongCall::LongCall(py::object callback) : callback_(std::move(callback)) {
  progress_.cancel = &flags_.cancel;
  if (!callback_.is_none()) {
    if (!PyCallable_Check(callback_.ptr()))
      throw py::type_error("progress: expected a callable (stage, fraction) or None");
    progress_.report = [this](std::string_view stage, double fraction) {
      if (flags_.cancel.load()) return;
      py::gil_scoped_acquire gil;
      try {
        callback_(std::string(stage), fraction);
      } catch (...) {
        callback_error_ = std::current_exception();
        flags_.cancel.store(true);
      }
    };
  }
  if (may_take_sigint()) {
    saved_ = std::make_unique<SavedHandler>();
    struct sigaction ours {};
    ours.sa_handler = on_sigint;
    sigemptyset(&ours.sa_mask);
    ours.sa_flags = SA_RESTART;
    previous_flags_ = g_sigint_flags.exchange(&flags_);
    if (sigaction(SIGINT, &ours, &saved_->action) == 0) {
      handler_installed_ = true;
    } else {
      g_sigint_flags.store(previous_flags_);
    }
  }
}

void LongCall::restore_signal_handler() {
  if (!handler_installed_) return;
  sigaction(SIGINT, &saved_->action, nullptr);
  g_sigint_flags.store(previous_flags_);
  handler_installed_ = false;
}

LongCall::~LongCall() {
  restore_signal_handler();
  // Ctrl-C came while the work was past its last check: Python sees it now instead.
  if (flags_.interrupted.load() && !interrupt_consumed_) PyErr_SetInterrupt();
}

}  // namespace treekit::python
