// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// A variable-step SUNDIALS integrator behind a small C++ interface, so the verification code and
// its headers never include SUNDIALS (src/verify/integrator.cpp does).  Host only: construction
// allocates and throws std::runtime_error if SUNDIALS cannot be set up; reset() and advance() are
// noexcept and report a SUNDIALS failure as a status, with the message in failure().
//
//   kCvodeBdf            CVODE, BDF orders 1-5, Newton iteration with the dense direct solver
//   kCvodeAdams          CVODE, Adams-Moulton orders 1-12, fixed-point iteration
//   kArkodeDormandPrince ARKODE ERKStep with the Dormand-Prince 5(4) table (MATLAB's ode45)

#include <cstddef>
#include <functional>
#include <memory>
#include <string>

namespace mobarm::verify {

/// The variable-step methods (see the file's header).
enum class Method { kCvodeBdf, kCvodeAdams, kArkodeDormandPrince };

/// The method as a report names it ("CVODE BDF (dense Newton)", ...).
[[nodiscard]] const char* method_name(Method m) noexcept;

/// Error tolerances of a variable-step integrator.
struct Tolerances {
  double relative = 1e-10;  ///< relative tolerance
  double absolute = 1e-12;  ///< absolute tolerance
};

/// What an integrator did.
struct IntegratorStats {
  long steps = 0;              ///< internal steps taken
  long rhs_evaluations = 0;    ///< right-hand side evaluations
  long reinitialisations = 0;  ///< restarts (one per discontinuity)
  double wall_s = 0.0;         ///< wall time spent integrating [s]
};

/// A variable-step SUNDIALS integrator (CVODE BDF or Adams, ARKODE Dormand-Prince; see the file's header)
/// with optional root finding.
class Integrator {
 public:
  /// The right-hand side dy/dt = f(t, y).
  using Rhs = std::function<void(double t, const double* y, double* dydt)>;
  /// Root functions g_i(t, y); a root is a sign change of any g_i.
  using Roots = std::function<void(double t, const double* y, double* g)>;

  /// An integrator of `size` states for `rhs` with `tolerances` and `root_count` root functions; throws
  /// std::runtime_error if SUNDIALS cannot be set up.
  Integrator(Method method, std::size_t size, Rhs rhs, Tolerances tolerances, std::size_t root_count = 0,
             Roots roots = {});
  ~Integrator();
  /// Moves the integrator (the SUNDIALS memory goes with it).
  Integrator(Integrator&&) noexcept;
  /// Moves the integrator (the SUNDIALS memory goes with it).
  Integrator& operator=(Integrator&&) noexcept;
  Integrator(const Integrator&) = delete;
  Integrator& operator=(const Integrator&) = delete;

  /// Restarts from (t, y): a discontinuity in the right-hand side (new held inputs, a mode change).
  /// False if SUNDIALS failed (failure() says how).
  bool reset(double t, const double* y) noexcept;

  /// What advance() returns.
  struct Advance {
    double t = 0.0;     ///< time reached
    bool root = false;  ///< stopped early at a root (CVODE only)
    bool ok = true;     ///< false: SUNDIALS failed (failure() says how), `t` is where it stopped
  };
  /// Integrates to `t_out` without stepping past it; `y` receives the state at the time reached.
  Advance advance(double t_out, double* y) noexcept;
  /// The last failure's message ("" if none).
  [[nodiscard]] const char* failure() const noexcept;

  /// Steps, evaluations, restarts and wall time so far.
  [[nodiscard]] IntegratorStats stats() const;
  /// The method it integrates with.
  [[nodiscard]] Method method() const noexcept;
  /// The number of states.
  [[nodiscard]] std::size_t size() const noexcept;

 private:
  struct Impl;
  bool fail(int flag, const char* what) noexcept;
  std::unique_ptr<Impl> impl_;
};

}  // namespace mobarm::verify
