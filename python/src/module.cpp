// `import treekit`: the tree, mesh, meshops, fillet and skin libraries from Python.

#include <exception>
#include <string>

#include <pybind11/pybind11.h>

#include "common.h"
#include "treekit/tree/errors.h"

namespace treekit::python {
namespace {

// The exception classes, made once when the module is imported (they live as long as the
// interpreter, like the module).
PyObject* g_error = nullptr;
PyObject* g_invalid_tree = nullptr;
PyObject* g_file_error = nullptr;
PyObject* g_invalid_parameter = nullptr;
PyObject* g_cancelled = nullptr;

PyObject* new_exception(py::module_& m, const char* name, const char* doc, py::handle bases) {
  const std::string full = "treekit." + std::string(name);
  PyObject* type = PyErr_NewExceptionWithDoc(full.c_str(), doc, bases.ptr(), nullptr);
  if (!type) throw py::error_already_set();
  m.add_object(name, py::handle(type));  // the module holds a reference; ours is kept too
  return type;
}

}  // namespace

void init_errors(py::module_& m) {
  g_error = new_exception(m, "Error",
                          "Base of every error treekit raises for bad input (treekit::Error). A ValueError; the "
                          "message is one line naming the file (or source) and the field.",
                          PyExc_ValueError);
  g_invalid_tree = new_exception(
      m, "InvalidTree", "A tree that violates the model's invariants (treekit::InvalidTree).", py::handle(g_error));
  // A file that cannot be read is an OSError too, so `except OSError` sees a missing file.
  g_file_error =
      new_exception(m, "FileError",
                    "A file that cannot be read or written: missing, truncated, foreign, corrupt, or with a bad field "
                    "(treekit::FileError). Both a treekit.Error and an OSError.",
                    py::make_tuple(py::handle(g_error), py::handle(PyExc_OSError)));
  g_invalid_parameter = new_exception(m, "InvalidParameter",
                                      "A parameter or option out of its documented range (treekit::InvalidParameter).",
                                      py::handle(g_error));
  g_cancelled =
      new_exception(m, "Cancelled",
                    "Long work stopped on request: Ctrl-C during a call, or a progress callback that raised "
                    "(treekit::Cancelled). A KeyboardInterrupt, not a treekit.Error, so `except treekit.Error` "
                    "and `except Exception` let it through.",
                    PyExc_KeyboardInterrupt);

  py::register_exception_translator([](std::exception_ptr p) {
    if (!p) return;
    try {
      std::rethrow_exception(p);
    } catch (const Cancelled& e) {
      PyErr_SetString(g_cancelled, e.what());
    } catch (const InvalidTree& e) {
      PyErr_SetString(g_invalid_tree, e.what());
    } catch (const FileError& e) {
      PyErr_SetString(g_file_error, e.what());
    } catch (const InvalidParameter& e) {
      PyErr_SetString(g_invalid_parameter, e.what());
    } catch (const Error& e) {
      PyErr_SetString(g_error, e.what());
    }
  });
}

}  // namespace treekit::python

PYBIND11_MODULE(treekit, m) {
  namespace tp = treekit::python;
  m.doc() =
      "treekit: model, mesh and animate trees as hierarchies of curves.\n\n"
      "grow() makes a Weber-Penn tree, pose() bends it in a force field, tubes() and leaves() mesh it,\n"
      "make_hero_mesh() fillets its junctions, bind() and deform() make a mesh follow a posed tree,\n"
      "check_mesh() proves a mesh closed and manifold. Units are metres, Z is up. Mesh and tree\n"
      "arrays are read-only NumPy views of the C++ storage. Errors are treekit.Error (a ValueError)\n"
      "and its subclasses, with the C++ library's one-line messages.";
  m.attr("__version__") = "0.1.0";
  tp::init_errors(m);
  tp::init_tree(m);
  tp::init_mesh(m);
  tp::init_meshops(m);
  tp::init_fillet(m);
  tp::init_skin(m);
}
