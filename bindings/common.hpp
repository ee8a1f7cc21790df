#pragma once
// Shared by the binding translation units: no logic beyond marshalling.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "mobarm/core/error.hpp"
#include "mobarm/robot/scenario.hpp"

namespace mobarm::bindings {

namespace py = pybind11;

void bind_lti(py::module_& m);
void bind_kinematics(py::module_& m);
void bind_control(py::module_& m);
void bind_robot(py::module_& m);
void bind_verify(py::module_& m);
void bind_probes(py::module_& m);
/// The scenario argument every robot-level binding takes: a preset name or a scenario dict.
robot::Scenario scenario_arg(const py::object& scenario);

/// A C++ Expected as a Python value, or the error as mobarm.ParameterError / UnreachableError.
template <class T>
T unwrap(Expected<T>&& r) {
  return value_or_throw(std::move(r));
}

/// A (N, k) C-contiguous float64 array from any array-like, or a ParameterError naming `name`.
inline py::array_t<double, py::array::c_style | py::array::forcecast> rows_of(const py::handle& values,
                                                                           const char* name, py::ssize_t k) {
  auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(values);
  if (!a) throw ParameterError(Error{ErrorCode::kWrongSize, name, 0.0, static_cast<double>(k)});
  if (a.ndim() == 1 && a.shape(0) == k) a = a.reshape({py::ssize_t(1), k});
  if (a.ndim() != 2 || a.shape(1) != k)
    throw ParameterError(Error{ErrorCode::kWrongSize, name, static_cast<double>(a.ndim() == 2 ? a.shape(1) : a.size()),
                               static_cast<double>(k)});
  return a;
}

}  // namespace mobarm::bindings
