// SPDX-License-Identifier: BSD-3-Clause
// SUNDIALS glue: CVODE (BDF + dense, Adams + fixed point) and ARKODE ERKStep (Dormand-Prince 5(4)).
#include "mobarm/verify/integrator.hpp"

#include <arkode/arkode_erkstep.h>
#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>
#include <sunnonlinsol/sunnonlinsol_fixedpoint.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <stdexcept>

namespace mobarm::verify {

const char* method_name(Method m) noexcept {
  switch (m) {
    case Method::kCvodeBdf: return "CVODE BDF (dense Newton)";
    case Method::kCvodeAdams: return "CVODE Adams (fixed point)";
    case Method::kArkodeDormandPrince: return "ARKODE ERK Dormand-Prince 5(4)";
  }
  return "?";
}

namespace {
void check(int flag, const char* what) {
  if (flag < 0) throw std::runtime_error(std::string("SUNDIALS ") + what + " failed with flag " + std::to_string(flag));
}
template <class T>
T* check_ptr(T* p, const char* what) {
  if (!p) throw std::runtime_error(std::string("SUNDIALS ") + what + " returned null");
  return p;
}
}  // namespace

struct Integrator::Impl {
  Method method;
  std::size_t n;
  Rhs rhs;
  Roots roots;
  std::size_t root_count;
  SUNContext context = nullptr;
  N_Vector y = nullptr;
  SUNMatrix matrix = nullptr;
  SUNLinearSolver linear = nullptr;
  SUNNonlinearSolver nonlinear = nullptr;
  void* memory = nullptr;
  IntegratorStats banked;  // counters of the runs before the last reinitialisation
  double wall = 0.0;
  char failure[192] = "";
  double t = 0.0;

  static int f(realtype t, N_Vector y, N_Vector ydot, void* self) {
    auto* impl = static_cast<Impl*>(self);
    impl->rhs(t, N_VGetArrayPointer(y), N_VGetArrayPointer(ydot));
    return 0;
  }
  static int g(realtype t, N_Vector y, realtype* gout, void* self) {
    auto* impl = static_cast<Impl*>(self);
    impl->roots(t, N_VGetArrayPointer(y), gout);
    return 0;
  }

  [[nodiscard]] bool cvode() const { return method != Method::kArkodeDormandPrince; }

  void counters(long& steps, long& evaluations) const {
    if (cvode()) {
      check(CVodeGetNumSteps(memory, &steps), "CVodeGetNumSteps");
      check(CVodeGetNumRhsEvals(memory, &evaluations), "CVodeGetNumRhsEvals");
    } else {
      check(ERKStepGetNumSteps(memory, &steps), "ERKStepGetNumSteps");
      check(ERKStepGetNumRhsEvals(memory, &evaluations), "ERKStepGetNumRhsEvals");
    }
  }

  ~Impl() {
    if (memory) {
      if (cvode())
        CVodeFree(&memory);
      else
        ERKStepFree(&memory);
    }
    if (nonlinear) SUNNonlinSolFree(nonlinear);
    if (linear) SUNLinSolFree(linear);
    if (matrix) SUNMatDestroy(matrix);
    if (y) N_VDestroy(y);
    if (context) SUNContext_Free(&context);
  }
};

Integrator::Integrator(Method method, std::size_t size, Rhs rhs, Tolerances tol, std::size_t root_count, Roots roots)
    : impl_(std::make_unique<Impl>()) {
  Impl& s = *impl_;
  s.method = method;
  s.n = size;
  s.rhs = std::move(rhs);
  s.roots = std::move(roots);
  s.root_count = root_count;
  check(SUNContext_Create(nullptr, &s.context), "SUNContext_Create");
  s.y = check_ptr(N_VNew_Serial(static_cast<sunindextype>(size), s.context), "N_VNew_Serial");
  N_VConst(0.0, s.y);
  if (s.cvode()) {
    s.memory = check_ptr(CVodeCreate(method == Method::kCvodeBdf ? CV_BDF : CV_ADAMS, s.context), "CVodeCreate");
    check(CVodeInit(s.memory, &Impl::f, 0.0, s.y), "CVodeInit");
    check(CVodeSetUserData(s.memory, &s), "CVodeSetUserData");
    check(CVodeSStolerances(s.memory, tol.relative, tol.absolute), "CVodeSStolerances");
    check(CVodeSetMaxNumSteps(s.memory, 1'000'000), "CVodeSetMaxNumSteps");
    if (method == Method::kCvodeBdf) {
      s.matrix = check_ptr(SUNDenseMatrix(static_cast<sunindextype>(size), static_cast<sunindextype>(size), s.context),
                           "SUNDenseMatrix");
      s.linear = check_ptr(SUNLinSol_Dense(s.y, s.matrix, s.context), "SUNLinSol_Dense");
      check(CVodeSetLinearSolver(s.memory, s.linear, s.matrix), "CVodeSetLinearSolver");
    } else {
      s.nonlinear = check_ptr(SUNNonlinSol_FixedPoint(s.y, 0, s.context), "SUNNonlinSol_FixedPoint");
      check(CVodeSetNonlinearSolver(s.memory, s.nonlinear), "CVodeSetNonlinearSolver");
    }
    if (root_count > 0) {
      check(CVodeRootInit(s.memory, static_cast<int>(root_count), &Impl::g), "CVodeRootInit");
      check(CVodeSetNoInactiveRootWarn(s.memory), "CVodeSetNoInactiveRootWarn");
    }
  } else {
    if (root_count > 0) throw std::runtime_error("root finding is only wired for CVODE");
    s.memory = check_ptr(ERKStepCreate(&Impl::f, 0.0, s.y, s.context), "ERKStepCreate");
    check(ERKStepSetUserData(s.memory, &s), "ERKStepSetUserData");
    // Selected explicitly: the 7-stage, order 5 (embedded 4) FSAL table of MATLAB's ode45.
    check(ERKStepSetTableNum(s.memory, ARKODE_DORMAND_PRINCE_7_4_5), "ERKStepSetTableNum");
    check(ERKStepSStolerances(s.memory, tol.relative, tol.absolute), "ERKStepSStolerances");
    check(ERKStepSetMaxNumSteps(s.memory, 1'000'000), "ERKStepSetMaxNumSteps");
  }
}

Integrator::~Integrator() = default;
Integrator::Integrator(Integrator&&) noexcept = default;
Integrator& Integrator::operator=(Integrator&&) noexcept = default;

bool Integrator::fail(int flag, const char* what) noexcept {
  if (flag >= 0) return false;
  std::snprintf(impl_->failure, sizeof impl_->failure, "SUNDIALS %s (%s) failed with flag %d at t = %.17g s", what,
                method_name(impl_->method), flag, impl_->t);
  return true;
}

bool Integrator::reset(double t, const double* y) noexcept {
  Impl& s = *impl_;
  long steps = 0, evaluations = 0;
  s.counters(steps, evaluations);
  s.banked.steps += steps;
  s.banked.rhs_evaluations += evaluations;
  ++s.banked.reinitialisations;
  std::memcpy(N_VGetArrayPointer(s.y), y, s.n * sizeof(double));
  s.t = t;
  if (s.cvode()) return !fail(CVodeReInit(s.memory, t, s.y), "CVodeReInit");
  return !fail(ERKStepReInit(s.memory, &Impl::f, t, s.y), "ERKStepReInit");
}

Integrator::Advance Integrator::advance(double t_out, double* y) noexcept {
  Impl& s = *impl_;
  const auto start = std::chrono::steady_clock::now();
  realtype reached = s.t;
  int flag = 0;
  bool failed = false;
  if (s.cvode()) {
    failed = fail(CVodeSetStopTime(s.memory, t_out), "CVodeSetStopTime");
    if (!failed) failed = fail(flag = CVode(s.memory, t_out, s.y, &reached, CV_NORMAL), "CVode");
  } else {
    failed = fail(ERKStepSetStopTime(s.memory, t_out), "ERKStepSetStopTime");
    if (!failed) failed = fail(flag = ERKStepEvolve(s.memory, t_out, s.y, &reached, ARK_NORMAL), "ERKStepEvolve");
  }
  s.t = reached;
  std::memcpy(y, N_VGetArrayPointer(s.y), s.n * sizeof(double));
  s.wall += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return {reached, !failed && s.cvode() && flag == CV_ROOT_RETURN, !failed};
}

const char* Integrator::failure() const noexcept { return impl_->failure; }

IntegratorStats Integrator::stats() const {
  IntegratorStats out = impl_->banked;
  long steps = 0, evaluations = 0;
  impl_->counters(steps, evaluations);
  out.steps += steps;
  out.rhs_evaluations += evaluations;
  out.wall_s = impl_->wall;
  return out;
}

Method Integrator::method() const noexcept { return impl_->method; }
std::size_t Integrator::size() const noexcept { return impl_->n; }

}  // namespace mobarm::verify
