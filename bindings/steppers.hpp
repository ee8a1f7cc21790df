// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// What the robot bindings (bindings/robot.cpp, bindings/plant.cpp) share: float64 views on
// C++-owned doubles, how often a long run looks at Ctrl-C, and the steppers.
#include <cstdint>
#include <string>

#include "common.hpp"

#include <structmember.h>  // after Python.h (through pybind11)

namespace mobarm::bindings {

/// A writable or read-only float64 view of `n` doubles at `data`, kept alive by `owner`.
inline py::array double_view(const py::object& owner, const double* data, py::ssize_t n, bool writable) {
  py::array a(py::dtype::of<double>(), {n}, {py::ssize_t(sizeof(double))}, data, owner);
  if (!writable) py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return a;
}

/// Ticks between two looks at Ctrl-C while the GIL is released (about 10 ms of simulation work).
inline constexpr std::int64_t kTicksPerSignalCheck = 1 << 17;

// ---------------------------------------------------------------------------------------------
// Steppers: the per-step call of a Python controller loop as a native vectorcall object, so that a
// step costs about one bare call (pybind11's dispatcher, which matches overloads and converts
// arguments generically, is what a per-step loop would otherwise pay for).

struct Stepper {
  PyObject_HEAD vectorcallfunc vectorcall;
  PyObject* owner;  // the RobotPlant / MobileManipulator, kept alive
  void* target;     // its PyPlant / PyRobot
};

inline PyObject* parameter_error_type = nullptr;  // mobarm.ParameterError, set by bind_robot

/// args[i] as a double (int, float, numpy scalar; not bool), or a ParameterError naming it.
inline bool read_number(PyObject* value, const char* name, double& out) {
  if (!PyBool_Check(value)) {
    out = PyFloat_AsDouble(value);
    if (!(out == -1.0 && PyErr_Occurred())) return true;
    PyErr_Clear();
  }
  const std::string text = py::repr(py::handle(value)).cast<std::string>();
  PyErr_SetString(parameter_error_type, (std::string(name) + " = " + text + ": expected a number").c_str());
  return false;
}

inline void stepper_dealloc(PyObject* self) {
  PyTypeObject* type = Py_TYPE(self);
  Py_XDECREF(reinterpret_cast<Stepper*>(self)->owner);
  type->tp_free(self);
  Py_DECREF(type);
}

inline PyMemberDef stepper_members[] = {
    {"__vectorcalloffset__", T_PYSSIZET, offsetof(Stepper, vectorcall), READONLY, nullptr},
    {nullptr, 0, 0, 0, nullptr}};

inline PyType_Slot stepper_slots[] = {
    {Py_tp_dealloc, reinterpret_cast<void*>(stepper_dealloc)},
    {Py_tp_call, reinterpret_cast<void*>(PyVectorcall_Call)},
    {Py_tp_members, stepper_members},
    {Py_tp_doc, const_cast<char*>("The step of one object as a native callable (see RobotPlant.stepper).")},
    {0, nullptr}};

inline PyType_Spec stepper_spec = {"mobarm._core.Stepper", sizeof(Stepper), 0,
                                   Py_TPFLAGS_DEFAULT | Py_TPFLAGS_HAVE_VECTORCALL, stepper_slots};

inline PyTypeObject* stepper_type = nullptr;

inline py::object make_stepper(const py::object& owner, void* target, vectorcallfunc call) {
  auto* s = PyObject_New(Stepper, stepper_type);
  if (!s) throw py::error_already_set();
  s->vectorcall = call;
  s->owner = owner.inc_ref().ptr();
  s->target = target;
  return py::reinterpret_steal<py::object>(reinterpret_cast<PyObject*>(s));
}

/// Creates the Stepper type and takes mobarm.ParameterError, once, before any stepper is made
/// (bind_robot).
inline void init_steppers(py::module_& m) {
  parameter_error_type = m.attr("ParameterError").ptr();
  stepper_type = reinterpret_cast<PyTypeObject*>(PyType_FromSpec(&stepper_spec));
  if (!stepper_type) throw py::error_already_set();
  m.attr("Stepper") = py::reinterpret_borrow<py::object>(reinterpret_cast<PyObject*>(stepper_type));
}

}  // namespace mobarm::bindings
