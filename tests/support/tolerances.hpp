// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// Named tolerances shared by the tests, each derived from epsilon or from a stated error bound.
#include <cmath>
#include <limits>
#include <string>

#include <catch2/catch.hpp>

#include "mobarm/core/error.hpp"

namespace mobarm::test {

inline constexpr double kMachineEps = std::numeric_limits<double>::epsilon();
/// docs/model.md section 12 item 2: ZOH matrices "to about 1e-15 absolute".
inline constexpr double kMatrixTol = 1e-15;

/// Two engines running the same laws in double whose arithmetic differs in rounding only (the
/// vector lanes' fused multiply-adds and sine against scalar libm), per signal and tick:
/// relative agreement, some 4,500 ulps at 1 (a run's states grow it from a few ulps per step).
inline constexpr double kEnginesAgreeRel = 1e-12;
/// The same in float (2^-23 = 1.2e-7 per rounding, grown over the run's 5e4 steps).
inline constexpr double kFloatEnginesAgreeRel = 1e-5;
/// The batched closed loop against N MobileManipulators, sample by sample, relative to at least 1.
/// Each signal's trajectory agrees within kEnginesAgreeRel of its own peak; a single sample of an
/// ill-conditioned law can move by more than 1e-12 of itself (the move-to-point law's bearing
/// atan2(dy, dx) millimetres from its goal, as an encoder-fed robot dithers there: 1.5e-11 of a
/// wheel reference in test_batched_manipulator.cpp, from pose differences of 1e-13).
inline constexpr double kClosedLoopEnginesAgreeRel = 1e-9;
/// A double computation against its closed form a few dozen roundings away (durations, points on
/// a line or an arc, profile peaks).
inline constexpr double kClosedFormRel = 1e-12;
/// A result a few roundings from exact, for a quantity of order 1: absolute, or relative (4.5
/// ulps at 1).
inline constexpr double kFewRoundings = 1e-15;
/// A result a few dozen roundings from exact (a chain of trigonometry, a small solve, a product
/// of transfer functions), for a quantity of order 1: 45 ulps at 1.
inline constexpr double kDozensOfRoundings = 1e-14;
/// A closed-form inverse taken back to its input (IK then FK near the workspace's edge, a
/// resolvent against the rational function it equals): its conditioning costs a few digits
/// beyond kClosedFormRel.
inline constexpr double kRoundTripAbs = 1e-10;
/// A sum of some 1e5 rounded terms against its exact value (each addition rounds by up to half
/// an ulp of the running sum): relative.
inline constexpr double kLongSumRel = 1e-10;
/// A figure printed with three decimals (the paper's tables, in mm or degrees): within one unit
/// of its last digit.
inline constexpr double kPrintedThreeDecimals = 1e-3;
/// What printing with three decimals can change a figure by: half its last digit, with the
/// computation's own roundings (in the printed unit) on top.
inline constexpr double kThreeDecimalRounding = kPrintedThreeDecimals / 2 + 1e-9;
/// The arm's inverse kinematics in float against double: float's 6e-8 relative rounding grown
/// through acos and atan2 of link lengths near 0.1 m, in rad and in m.
inline constexpr double kFloatArmRad = 2e-5;
inline constexpr double kFloatArmM = 2e-6;
/// docs/model.md section 12 item 2: step values to 1e-9 relative; what verification 1 holds the
/// fixed-step core to against the sampled-data SUNDIALS run.
inline constexpr double kStepValuesRel = 1e-9;
/// A state its loop holds (the arm at home while the base drives, a robot parked or commanded to
/// hold): it moves by no more than rounding grown over a run [m or rad].
inline constexpr double kHeldAbs = 1e-9;
/// A loop settled on a constant setpoint after several of its time constants: what is left of its
/// slowest pole [the signal's unit].
inline constexpr double kSettledAbs = 1e-6;
/// A loop's margins and crossovers against an independent frequency sweep or python-control's:
/// both find the same crossings, each to its root finder's tolerance (relative).
inline constexpr double kMarginsRel = 1e-6;
/// An arm target reached: the tool within 1 mm of it (the supervisor's 0.5 deg joint tolerance at
/// the arm's 0.1 m reach is 0.9 mm) [m].
inline constexpr double kTargetReachedM = 1e-3;

/// |a - b| <= rel * max(|a|, |b|).
inline bool close_relative(double a, double b, double rel) {
  return std::abs(a - b) <= rel * std::max(std::abs(a), std::abs(b));
}

/// The message an Error produces, to check that it names the parameter and quotes the value.
inline std::string message_of(const Error& e) { return describe(e); }

}  // namespace mobarm::test
