// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// Shared by the binding translation units: no logic beyond marshalling.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <atomic>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "mobarm/core/error.hpp"
#include "mobarm/robot/robot_plant.hpp"
#include "mobarm/robot/scenario.hpp"

namespace mobarm::bindings {

namespace py = pybind11;

void bind_lti(py::module_& m);
void bind_kinematics(py::module_& m);
void bind_control(py::module_& m);
void bind_path(py::module_& m);
void bind_scenario(py::module_& m);
void bind_records(py::module_& m);
void bind_robot(py::module_& m);
void bind_encoder(py::module_& m);
void bind_plant(py::module_& m);
void bind_verify(py::module_& m);
void bind_tasks(py::module_& m);
void bind_probes(py::module_& m);
void bind_batched(py::module_& m);
void bind_hil(py::module_& m);
/// The scenario argument every robot-level binding takes: a preset name or a scenario dict.
robot::Scenario scenario_arg(const py::object& scenario);
/// A scenario as the flat dict of dotted keys Python holds (bindings/scenario.cpp).
py::dict scenario_to_dict(const robot::Scenario& s);

/// Raised as mobarm.ParameterError: an argument of the wrong kind (a string for a number, an
/// integer beyond 64 bits), named with its value.
struct BadArgument : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

/// repr(value), cut to a line (a 400-digit integer is named by its first digits).
inline std::string shown(const py::handle& value) {
  std::string text = py::repr(value).cast<std::string>();
  if (text.size() > 60) text = text.substr(0, 40) + "...(" + std::to_string(text.size()) + " characters)";
  return text;
}

[[noreturn]] inline void reject_argument(const char* name, const py::handle& value, const char* expected) {
  throw BadArgument(std::string(name) + " = " + shown(value) + ": expected " + expected);
}

/// `value` as one of the names in `choices` (a str); otherwise BadArgument naming `name`, the value
/// as typed and every choice.
template <class Names>
std::string choice_arg(const char* name, const py::handle& value, const Names& choices) {
  if (py::isinstance<py::str>(value)) {
    const auto text = value.cast<std::string>();
    for (std::string_view c : choices)
      if (text == c) return text;
  }
  std::string expected;
  std::size_t k = 0;
  for (std::string_view c : choices) {
    expected += (k == 0 ? "'" : k + 1 == std::size(choices) ? " or '" : ", '") + std::string(c) + "'";
    ++k;
  }
  reject_argument(name, value, expected.c_str());
}

/// True for an array with at least one dimension (numpy's, or anything with a non-zero `ndim`):
/// one number is wanted, and an array of one element would silently stand for it.
inline bool is_array_of_values(const py::handle& value) {
  if (!py::hasattr(value, "ndim") || !py::hasattr(value, "shape")) return false;
  try {
    return value.attr("ndim").cast<long long>() != 0;
  } catch (const py::cast_error&) {
    return false;
  }
}

/// "A number from Python", the one definition (the Python layer asks it through
/// _core.is_real_number): int, float, numpy integer and floating scalars, anything else with
/// __float__ (Fraction, Decimal); not bool or numpy bool, not complex (a numpy complex scalar has
/// a __float__ that drops the imaginary part), not str, bytes, None or an array of any shape.
inline bool is_real_number(const py::handle& value) {
  if (py::isinstance<py::bool_>(value) || py::isinstance<py::str>(value) || py::isinstance<py::bytes>(value) ||
      value.is_none() || !py::hasattr(value, "__float__") || is_array_of_values(value))
    return false;
  if (py::hasattr(py::type::of(value), "dtype")) {
    const auto kind = py::str(value.attr("dtype").attr("kind")).cast<std::string>();
    if (kind == "b" || kind == "c") return false;
  }
  return true;
}

/// A number (is_real_number) as a double; otherwise a ParameterError naming `name`.  Range checks
/// are the callee's.
inline double real_arg(const char* name, const py::handle& value) {
  if (is_array_of_values(value))
    reject_argument(
        name, value,
        ("one number (got an array of shape " + py::str(value.attr("shape")).cast<std::string>() + ")").c_str());
  if (!is_real_number(value)) reject_argument(name, value, "a number");
  try {
    return py::float_(py::reinterpret_borrow<py::object>(value)).cast<double>();
  } catch (py::error_already_set&) {  // OverflowError: an int beyond the double range
    reject_argument(name, value, "a number that fits a double");
  }
}

/// True or False (a Python bool or numpy bool; not an int, a string or None).
inline bool bool_arg(const char* name, const py::handle& value) {
  if (py::isinstance<py::bool_>(value)) return value.cast<bool>();
  if (py::hasattr(py::type::of(value), "dtype") && py::hasattr(value, "ndim") && value.attr("ndim").cast<int>() == 0 &&
      py::str(value.attr("dtype").attr("kind")).cast<std::string>() == "b")
    return py::bool_(py::reinterpret_borrow<py::object>(value)).cast<bool>();
  reject_argument(name, value, "True or False");
}

/// A whole number in [lo, hi] (int, numpy integer, anything with __index__; not bool or float).
inline std::int64_t count_arg(const char* name, const py::handle& value, std::int64_t lo, std::int64_t hi) {
  if (py::isinstance<py::bool_>(value) || !py::hasattr(value, "__index__") || is_array_of_values(value))
    reject_argument(name, value, "an integer");
  if (py::hasattr(py::type::of(value), "dtype") && py::str(value.attr("dtype").attr("kind")).cast<std::string>() == "b")
    reject_argument(name, value, "an integer");
  const py::int_ i = py::reinterpret_steal<py::int_>(PyNumber_Index(value.ptr()));
  if (!i) throw py::error_already_set();
  const py::int_ low(lo), high(hi);
  if (i < low || i > high)
    throw BadArgument(std::string(name) + " = " + shown(value) + ": must lie in [" + std::to_string(lo) + ", " +
                      std::to_string(hi) + "]");
  return i.cast<std::int64_t>();
}

/// Raised as mobarm.Cancelled when long work stops because its `cancel` event was set (run_batch
/// sets it for the runs still going when one fails or Ctrl-C arrives).
struct Cancelled : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// One call at a time per object.  The GIL is released while the core works, so without this a
/// second thread could step the same state mid-run; a concurrent call is refused, never queued
/// (queueing would hide the bug and could deadlock a caller holding the object's other locks).
class BusyFlag {
 public:
  class Hold {
   public:
    Hold(BusyFlag& flag, const char* type) : flag_(flag) {
      if (!flag_.try_acquire()) throw std::runtime_error(in_use_message(type));
    }
    ~Hold() { flag_.release(); }
    Hold(const Hold&) = delete;
    Hold& operator=(const Hold&) = delete;

   private:
    BusyFlag& flag_;
  };

  [[nodiscard]] bool try_acquire() noexcept { return !busy_.exchange(true, std::memory_order_acquire); }
  void release() noexcept { busy_.store(false, std::memory_order_release); }
  static std::string in_use_message(const char* type) {
    return std::string(type) + " is in use by another thread (one call at a time per object)";
  }

 private:
  std::atomic<bool> busy_{false};
};

/// Ctrl-C and cancellation for work that runs with the GIL released: poll() reacquires the GIL
/// briefly and looks at pending signals (they are delivered to the main thread only) and at
/// `cancel` (anything with is_set(), e.g. threading.Event).  After poll() returned true, raise()
/// (GIL held) throws KeyboardInterrupt, the Python error that occurred, or mobarm.Cancelled.
class Interruption {
 public:
  explicit Interruption(py::object cancel = py::none()) : cancel_(std::move(cancel)) {
    if (!cancel_.is_none() && !py::hasattr(cancel_, "is_set"))
      reject_argument("cancel", cancel_, "an object with is_set() (threading.Event)");
  }
  bool poll() {
    py::gil_scoped_acquire acquire;
    if (PyErr_CheckSignals() != 0) return python_error_ = true;
    if (cancel_.is_none()) return false;
    try {
      return cancel_.attr("is_set")().cast<bool>();
    } catch (py::error_already_set& e) {
      e.restore();
      return python_error_ = true;
    }
  }
  [[noreturn]] void raise(const char* what) const {
    if (python_error_) throw py::error_already_set();
    throw Cancelled(std::string(what) + " cancelled");
  }

 private:
  py::object cancel_;
  bool python_error_ = false;
};

/// A C++ Expected as a Python value, or the error as mobarm.ParameterError / UnreachableError.
template <class T>
T unwrap(Expected<T>&& r) {
  return value_or_throw(std::move(r));
}

/// The error as the Python exception it raises (mobarm.ParameterError or UnreachableError), not
/// raised: an entry of a result that holds each run's outcome.
inline py::object error_object(const Error& e) {
  const py::module_ core = py::module_::import("mobarm._core");
  return core.attr(e.is_unreachable() ? "UnreachableError" : "ParameterError")(describe(e));
}

/// Refuses an array that is not of real numbers, naming `name` and the dtype.
inline void require_real_numbers(const py::array& raw, const py::handle& values, const char* name) {
  const char kind = raw.dtype().kind();
  if (kind != 'f' && kind != 'i' && kind != 'u')
    reject_argument(name, values,
                    ("an array of real numbers (got dtype " + py::str(raw.dtype()).cast<std::string>() + ")").c_str());
}

/// A (N, k) C-contiguous float64 array from any array-like, or a ParameterError naming `name`.
inline py::array_t<double, py::array::c_style | py::array::forcecast> rows_of(const py::handle& values,
                                                                              const char* name, py::ssize_t k) {
  // Casting is for numbers only: a complex array would lose its imaginary part, strings and
  // objects ("1.5", None) would be parsed or fail half-way, booleans are masks given by mistake.
  if (const auto raw = py::array::ensure(values)) {
    require_real_numbers(raw, values, name);
  } else {
    PyErr_Clear();
  }
  auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(values);
  if (!a) {
    PyErr_Clear();
    reject_argument(name, values, "an array of numbers");
  }
  if (a.ndim() == 1 && a.shape(0) == k) a = a.reshape({py::ssize_t(1), k});
  if (a.ndim() != 2 || a.shape(1) != k)
    throw ParameterError(Error{ErrorCode::kWrongSize, name, static_cast<double>(a.ndim() == 2 ? a.shape(1) : a.size()),
                               static_cast<double>(k)});
  return a;
}

/// A column of N numbers (shape (N,) or (N, 1)) as an (N, 1) float64 array, checked as rows_of does.
inline py::array_t<double, py::array::c_style | py::array::forcecast> column_of(const py::handle& values,
                                                                                const char* name) {
  if (const auto raw = py::array::ensure(values); raw && raw.ndim() == 1)
    return rows_of(raw.attr("reshape")(-1, 1), name, 1);
  PyErr_Clear();
  return rows_of(values, name, 1);
}

/// A float64 array of real numbers from any array-like with exactly `ndim` dimensions (1: a
/// vector, 2: a matrix), or a ParameterError naming `name`: a scalar, a string, a complex or
/// boolean array, or an array of another dimension is refused, never reshaped.
inline py::array_t<double, py::array::c_style | py::array::forcecast> array_of(const py::handle& values,
                                                                               const char* name, int ndim) {
  if (py::isinstance<py::str>(values) || py::isinstance<py::bytes>(values) || values.is_none())
    reject_argument(name, values, ndim == 1 ? "a sequence of numbers" : "a matrix of numbers");
  if (const auto raw = py::array::ensure(values)) {
    require_real_numbers(raw, values, name);
  } else {
    PyErr_Clear();
  }
  auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(values);
  if (!a) {
    PyErr_Clear();
    reject_argument(name, values, ndim == 1 ? "a sequence of numbers" : "a matrix of numbers");
  }
  if (a.ndim() != ndim)
    reject_argument(
        name, values,
        (std::string(ndim == 1 ? "one dimension" : "two dimensions") + " (got " + std::to_string(a.ndim()) + ")")
            .c_str());
  return a;
}

/// One row of k numbers (a list, tuple or array of shape (k,) or (1, k)).
inline std::vector<double> one_row(const py::handle& values, const char* name, py::ssize_t k) {
  const auto a = rows_of(values, name, k);
  if (a.shape(0) != 1)
    throw ParameterError(Error{ErrorCode::kWrongSize, name, static_cast<double>(a.size()), double(k)});
  return {a.data(), a.data() + k};
}

/// A C++ table of names (an enum's, in its order) as a Python tuple of str.
template <class Names>
py::tuple names_tuple(const Names& names) {
  py::tuple out(names.size());
  for (std::size_t i = 0; i < names.size(); ++i) out[i] = py::str(std::string(names[i]));
  return out;
}

// ---------------------------------------------------------------------------------------------
// The plant's records in Python, from their schemas (robot::plant_input_fields,
// plant_output_fields): the views' sizes and descriptions and the simulate() results.

/// The components of every field of `fields` read from a `Record`.
template <class Record, class Fields>
constexpr std::size_t plant_width(const Fields& fields) {
  std::size_t n = 0;
  robot::for_each_plant_field(fields, [&](const auto& f) { n += robot::plant_width_v<decltype(f), Record>; });
  return n;
}

/// "name (rows, k): description [unit]" for every field of a `Record` schema, joined (rows ""
/// gives "name: ...").
template <class Record, class Fields>
std::string plant_fields_text(const Fields& fields, const std::string& rows) {
  std::string out;
  robot::for_each_plant_field(fields, [&](const auto& f) {
    if (!out.empty()) out += "; ";
    out.append(f.name);
    if (!rows.empty())
      out.append(" (")
          .append(rows)
          .append(", ")
          .append(std::to_string(robot::plant_width_v<decltype(f), Record>))
          .append(")");
    out.append(": ").append(f.description).append(" [").append(f.unit).append("]");
  });
  return out;
}

/// One float64 array per field of a plant schema, shaped (prefix..., k), written row by row with
/// the GIL released (write() touches only the arrays' memory); dict() hands them to Python by
/// name.  A row is the flat index over the prefix dimensions.
template <class Record, class Fields>
class PlantColumns {
 public:
  PlantColumns(const Fields& fields, std::vector<py::ssize_t> prefix) : fields_(fields) {
    robot::for_each_plant_field(fields_, [&](const auto& f) {
      const auto k = static_cast<py::ssize_t>(robot::plant_width_v<decltype(f), Record>);
      std::vector<py::ssize_t> shape = prefix;
      shape.push_back(k);
      py::array_t<double> a(shape);
      data_.push_back(a.mutable_data());
      arrays_.push_back(std::move(a));
      names_.emplace_back(f.name);
    });
  }
  PlantColumns(const Fields& fields, py::ssize_t rows) : PlantColumns(fields, std::vector<py::ssize_t>{rows}) {}

  /// Row `row` from `record`.
  void write(std::int64_t row, const Record& record) noexcept {
    std::size_t c = 0;
    robot::for_each_plant_field(fields_, [&](const auto& f) {
      const auto values = f.get(record);
      double* out = data_[c++] + row * static_cast<std::int64_t>(values.size());
      for (std::size_t i = 0; i < values.size(); ++i) out[i] = static_cast<double>(values[i]);
    });
  }

  /// Doubles per row, over every field.
  [[nodiscard]] double doubles_per_row() const noexcept {
    double n = 0;
    for (const auto& a : arrays_) n += double(a.shape(a.ndim() - 1));
    return n;
  }

  /// The arrays by field name, added to `out`.
  py::dict dict(py::dict out = py::dict()) const {
    for (std::size_t i = 0; i < arrays_.size(); ++i) out[names_[i].c_str()] = arrays_[i];
    return out;
  }

 private:
  Fields fields_;
  std::vector<double*> data_;
  std::vector<py::array_t<double>> arrays_;
  std::vector<std::string> names_;
};

}  // namespace mobarm::bindings
