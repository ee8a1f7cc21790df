// SPDX-License-Identifier: BSD-3-Clause
// LTI helpers with python-control / scipy.signal conventions: dynamic sizes at this edge only.
#include <array>
#include <span>
#include <string>
#include <string_view>

#include "common.hpp"
#include "mobarm/lti/delay_line.hpp"
#include "mobarm/lti/discretize.hpp"
#include "mobarm/lti/pade.hpp"
#include "mobarm/lti/state_space.hpp"

namespace mobarm::bindings {
namespace {

using Matrix = Eigen::MatrixXd;
using Matrices = std::tuple<Matrix, Matrix, Matrix, Matrix>;

template <int N>
Matrices tf2ss_order(std::span<const double> num, std::span<const double> den) {
  const auto s = unwrap(lti::tf2ss<N>(num, den));
  return {s.a, s.b, s.c, s.d};
}

template <int... N>
Matrices tf2ss_dispatch(std::span<const double> num, std::span<const double> den, std::integer_sequence<int, N...>) {
  const int order = static_cast<int>(den.size()) - 1;
  Matrices out;
  const bool found = ((order == N + 1 ? (out = tf2ss_order<N + 1>(num, den), true) : false) || ...);
  if (!found) throw ParameterError(Error{ErrorCode::kOutOfRange, "len(den) - 1 (order)", double(order), 1.0, 10.0});
  return out;
}

lti::Discretization method_from(const py::handle& value) {
  constexpr std::array<std::string_view, 3> kMethods{"zoh", "tustin", "bilinear"};
  const std::string name = choice_arg("method", value, kMethods);
  return name == "zoh" ? lti::Discretization::kZeroOrderHold : lti::Discretization::kTustin;
}

/// The largest |entry| of `m` (0 for an empty matrix).
double largest(const Matrix& m) { return m.size() ? m.cwiseAbs().maxCoeff() : 0.0; }

void require_shape(const Matrix& m, Eigen::Index rows, Eigen::Index cols, const char* name) {
  if (m.rows() != rows) throw ParameterError(Error{ErrorCode::kWrongSize, name, double(m.rows()), double(rows)});
  if (m.cols() != cols) throw ParameterError(Error{ErrorCode::kWrongSize, name, double(m.cols()), double(cols)});
}

using PyDelayLine = lti::DelayLine<double, 16384>;

}  // namespace

void bind_lti(py::module_& m) {
  m.def(
      "tf2ss",
      [](const py::object& num_arg, const py::object& den_arg) {
        const auto num = array_of(num_arg, "num", 1), den = array_of(den_arg, "den", 1);
        return tf2ss_dispatch(std::span<const double>(num.data(), std::size_t(num.size())),
                              std::span<const double>(den.data(), std::size_t(den.size())),
                              std::make_integer_sequence<int, 10>{});
      },
      py::arg("num"), py::arg("den"),
      "Transfer function num(s)/den(s) (highest power first, order 1..10) to controllable canonical\n"
      "form (A, B, C, D) as float64 arrays. Raises ParameterError for den[0] = 0, an improper or\n"
      "non-finite transfer function.");
  m.def(
      "c2d",
      [](const py::object& a_arg, const py::object& b_arg, const py::object& c_arg, const py::object& d_arg,
         const py::object& dt_arg, const py::object& method, const py::object& prewarp) {
        const auto matrix = [](const py::object& value, const char* name) {
          const auto rows = array_of(value, name, 2);
          return Matrix(Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
              rows.data(), rows.shape(0), rows.shape(1)));
        };
        const Matrix a = matrix(a_arg, "A"), b = matrix(b_arg, "B"), c = matrix(c_arg, "C"), d = matrix(d_arg, "D");
        const double dt = real_arg("dt", dt_arg);
        const double prewarp_frequency = prewarp.is_none() ? 0.0 : real_arg("prewarp_frequency", prewarp);
        require_shape(a, a.rows(), a.rows(), "A (square)");
        require_shape(b, a.rows(), b.cols(), "B rows");
        require_shape(c, c.rows(), a.rows(), "C cols");
        require_shape(d, c.rows(), b.cols(), "D");
        Matrix ad(a.rows(), a.cols()), bd(b.rows(), b.cols()), cd(c.rows(), c.cols()), dd(d.rows(), d.cols());
        if (auto e = lti::detail::discretize(a, b, c, d, dt, method_from(method), prewarp_frequency, ad, bd, cd, dd)) {
          // The discretised matrices are derived: an overflow there is named by the input that
          // drives it (the larger of |A| dt and |B| dt), never as "Ad".
          const std::string_view name = e->parameter;
          if (name != "Ad" && name != "Bd" && name != "Cd" && name != "Dd" && name != "I - A*dt/2")
            throw ParameterError(*e);
          const bool from_a = largest(a) >= largest(b);
          throw ParameterError(blamed_on(*e, from_a ? "A (its largest |entry|)" : "B (its largest |entry|)",
                                         from_a ? largest(a) : largest(b)));
        }
        return Matrices{ad, bd, cd, dd};
      },
      py::arg("A"), py::arg("B"), py::arg("C"), py::arg("D"), py::arg("dt"), py::arg("method") = "zoh",
      py::arg("prewarp_frequency") = py::none(),
      "Continuous (A, B, C, D) to discrete at sample period dt [s]: 'zoh' through the matrix\n"
      "exponential of [[A, B], [0, 0]] dt, or 'tustin'/'bilinear' (optional prewarp frequency\n"
      "[rad/s]). Same realisation as scipy.signal.cont2discrete.");
  m.def(
      "pade",
      [](const py::object& delay_s, const py::object& order) {
        const auto p =
            unwrap(lti::pade(real_arg("delay_s", delay_s), static_cast<int>(count_arg("order", order, 1, 10))));
        const auto n = p.numerator(), d = p.denominator();
        return py::make_tuple(std::vector<double>(n.begin(), n.end()), std::vector<double>(d.begin(), d.end()));
      },
      py::arg("delay_s"), py::arg("order"),
      "(n, n) Padé approximant of exp(-delay_s s), order 1..10: (num, den), highest power first,\n"
      "monic denominator (the python-control / MATLAB convention).");
  m.def(
      "delay_samples",
      [](const py::object& delay_s, const py::object& dt) {
        return unwrap(lti::delay_samples(real_arg("delay_s", delay_s), real_arg("dt", dt)));
      },
      py::arg("delay_s"), py::arg("dt"),
      "Whole samples in delay_s [s] at dt [s]; raises ParameterError if the ratio is not an integer.");

  py::class_<PyDelayLine>(m, "DelayLine",
                          "Exact transport delay of round(delay_s/dt) samples on a ring buffer: y[k] = u[k-N].")
      .def(py::init([](const py::object& delay_s, const py::object& dt) {
             return unwrap(PyDelayLine::create(real_arg("delay_s", delay_s), real_arg("dt", dt)));
           }),
           py::arg("delay_s"), py::arg("dt"))
      .def("step", &PyDelayLine::step, py::arg("u"), "Pushes u[k], returns u[k-N].")
      .def_property_readonly("samples", &PyDelayLine::samples, "N [samples]")
      .def("reset", &PyDelayLine::reset, py::arg("value") = 0.0,
           "Fills the buffer with `value` (the output of the next N steps).");
}

}  // namespace mobarm::bindings
