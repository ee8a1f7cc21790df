// SPDX-License-Identifier: BSD-3-Clause
// Arithmetic on lanes: one value per robot of a batch, a vector of W of them at a time, in GCC's
// vector extensions.  Written against vectors explicitly rather than left to the auto-vectoriser:
// GCC 12 does not if-convert a compensated sum under -ftrapping-math nor a conditional store, so a
// plain loop over robots stays scalar (slower than the scalar plants: docs/performance.md).  Every branch is a select.
//
// Why vector extensions and not std::experimental::simd: the same source compiles for any width on
// any instruction level, including inside a function that carries its own target attribute (the
// x86-64-v3 and -v4 versions of a kernel chosen at run time, see InstructionLevel); simd's types
// are fixed by the build's flags, so a v4 function would still get the baseline's 2-double vectors.
//
// sincos() is Cephes' (Moshier) reduction and polynomials in lane arithmetic, within 2 ulp of
// std::sin / std::cos for |x| < 1e4 and 1e-30 absolute at their zeros
// (tests/robot/test_batched_plant.cpp); libm's are calls, one lane at a time, and take the lanes
// beyond 1e4 rad.
#pragma once

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <numbers>
#include <type_traits>
#include <utility>

#include "mobarm/core/numeric.hpp"

/// 1 where the x86-64-v3 and -v4 versions of the batched kernels are compiled (GCC on x86-64:
/// target attributes with x86-64-vN levels), 0 elsewhere (one version, the build's).  A build whose
/// own flags already reach AVX (-march=native, the `native` preset) is its own widest level: its
/// inline functions carry that CPU's features, which a target("arch=x86-64-vN") function may not
/// inline, and the build's vectors are at least as wide as v3's.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && !defined(__AVX__)
#define MOBARM_LANES_X86_LEVELS 1
#else
#define MOBARM_LANES_X86_LEVELS 0
#endif

/// 1 where a vector of 32 bytes runs only in AVX code (the x86-64-v3 and v4 kernels, or a build
/// whose own flags reach AVX), so that Lanes::select may blend on the mask's sign bits.
#if MOBARM_LANES_X86_LEVELS || defined(__AVX__)
#define MOBARM_LANES_BLEND_32 1
#else
#define MOBARM_LANES_BLEND_32 0
#endif

/// Marks a lambda always_inline where the compiler takes the attribute there.  GCC: a kernel's
/// lambdas must be inlined into the instruction level's entry point to get its vectors, and only
/// the GNU spelling reaches the call operator there (`[[gnu::always_inline]]` in that position
/// appertains to its type and is dropped without a word: the x86-64-v3 kernel then ran baseline
/// code; docs/performance.md has the figures).  Clang has no such entry points here and warns
/// about the attribute's position.
#if defined(__clang__)
#define MOBARM_INLINE_LAMBDA
#else
#define MOBARM_INLINE_LAMBDA __attribute__((always_inline))
#endif

namespace mobarm::lanes {

/// The instruction levels a batched kernel is compiled for.  kBuild is whatever the build's flags
/// give (x86-64 baseline by default: SSE2, 2 doubles per vector); the x86-64-v3 (AVX2, FMA: 4
/// doubles) and x86-64-v4 (AVX-512: 8 doubles) versions are compiled beside it and chosen at run
/// time when the CPU has them, so one binary (the Python wheel) runs everywhere and uses what it finds.
enum class InstructionLevel : int {
  kBuild = 0,      ///< The build's own flags.
  kX86_64_V3 = 3,  ///< AVX2 + FMA (Haswell, Zen and later).
  kX86_64_V4 = 4,  ///< AVX-512 F/BW/CD/DQ/VL (Skylake-SP, Zen 4 and later).
};

/// The name of a level as printed by the benchmark and the Python binding.
[[nodiscard]] constexpr const char* name(InstructionLevel level) noexcept {
  switch (level) {
    case InstructionLevel::kX86_64_V3: return "x86-64-v3";
    case InstructionLevel::kX86_64_V4: return "x86-64-v4";
    default: return "build";
  }
}

/// Whether this CPU can run `level` (kBuild always).
[[nodiscard]] inline bool supported(InstructionLevel level) noexcept {
#if MOBARM_LANES_X86_LEVELS
  switch (level) {
    case InstructionLevel::kX86_64_V3: return __builtin_cpu_supports("x86-64-v3");
    case InstructionLevel::kX86_64_V4: return __builtin_cpu_supports("x86-64-v4");
    default: return true;
  }
#else
  return level == InstructionLevel::kBuild;
#endif
}

/// The widest level this CPU runs.
[[nodiscard]] inline InstructionLevel widest_supported() noexcept {
  if (supported(InstructionLevel::kX86_64_V4)) return InstructionLevel::kX86_64_V4;
  if (supported(InstructionLevel::kX86_64_V3)) return InstructionLevel::kX86_64_V3;
  return InstructionLevel::kBuild;
}

/// The vector width in bytes the build's own flags give.
inline constexpr int kBuildVectorBytes =
#if defined(__AVX512F__)
    64;
#elif defined(__AVX__)
    32;
#else
    16;
#endif

/// How many `Scalar`s one of the build's vectors holds, at most `most`: the width a kernel over a
/// few values (a robot's four servos) uses, since GCC does compare a vector wider than the
/// hardware's lane by lane, with a branch-free but scalar sequence per lane.
template <typename Scalar>
[[nodiscard]] constexpr int build_width(int most) noexcept {
  const int fit = kBuildVectorBytes / int(sizeof(Scalar));
  return fit < most ? fit : most;
}

namespace detail {
/// Whether any lane of the mask `m` (a GCC vector of integer lanes) is set: the halves OR-ed
/// together until two lanes are left (a shuffle and an OR per halving: 5 instructions for four
/// lanes of AVX2, where a lane-by-lane OR takes 9).
template <typename M>
[[nodiscard, gnu::always_inline]] inline bool any_lane(const M& m) noexcept {
  using Bits = std::make_unsigned_t<std::remove_cvref_t<decltype(m[0])>>;
  constexpr int kLanes = int(sizeof(M) / sizeof(Bits));
  if constexpr (kLanes <= 2) {
    Bits found = 0;
    for (int k = 0; k < kLanes; ++k) found |= static_cast<Bits>(m[k]);
    return found != 0;
  } else {
    const auto half = [&]<int... K>(std::integer_sequence<int, K...>, auto offset) MOBARM_INLINE_LAMBDA {
      return __builtin_shufflevector(m, m, (K + decltype(offset)::value)...);
    };
    constexpr auto kHalf = std::make_integer_sequence<int, kLanes / 2>{};
    return any_lane(half(kHalf, std::integral_constant<int, 0>{}) |
                    half(kHalf, std::integral_constant<int, kLanes / 2>{}));
  }
}
}  // namespace detail

/// W lanes of `Scalar` (float or double): the vector, its mask (all bits set where true) and the
/// operations a batched kernel needs, every one inlined so that it takes its caller's target.
template <typename Scalar, int W>
struct Lanes {
  static_assert(std::is_same_v<Scalar, float> || std::is_same_v<Scalar, double>);
  static_assert(W >= 1 && (W & (W - 1)) == 0, "a vector holds a power of two of lanes");
  /// The lane's unsigned bits.
  using Bits = std::conditional_t<sizeof(Scalar) == 8, std::uint64_t, std::uint32_t>;
  /// W values.
  using Vector [[gnu::vector_size(W * sizeof(Scalar))]] = Scalar;
  /// W truth values (all bits set: true), as comparisons give them.
  using Mask [[gnu::vector_size(W * sizeof(Scalar))]] = std::make_signed_t<Bits>;
  /// W 32-bit integers (the octant in sincos).
  using Int [[gnu::vector_size(W * sizeof(std::int32_t))]] = std::int32_t;
  /// W lanes' bits, for the bit operations.
  using Unsigned [[gnu::vector_size(W * sizeof(Scalar))]] = Bits;
  /// The number of lanes.
  static constexpr int kWidth = W;

  /// `v` in every lane.
  [[gnu::always_inline]] static Vector splat(Scalar v) noexcept { return v - Vector{}; }  // -0 stays -0
  /// The W values from `p` on (any alignment).
  [[gnu::always_inline]] static Vector load(const Scalar* p) noexcept {
    Vector v;
    std::memcpy(&v, p, sizeof v);
    return v;
  }
  /// Lane k of the four `columns` as four consecutive values at `first` plus k `stride` bytes, for
  /// each of the W lanes: a batch's columns written into its robots' records (four consecutive
  /// fields of each).  A 4 x 4 transpose in registers for doubles in vectors of four or eight
  /// (one instruction per value where a value at a time takes two), value by value otherwise.
  [[gnu::always_inline]] static void store_rows(const Vector (&columns)[4], Scalar* first,
                                                std::size_t stride) noexcept {
    char* out = reinterpret_cast<char*>(first);
    if constexpr (std::is_same_v<Scalar, double> && W == 4) {
      const Vector& a = columns[0];
      const Vector& b = columns[1];
      const Vector& c = columns[2];
      const Vector& d = columns[3];
      const Vector ab_even = __builtin_shufflevector(a, b, 0, 4, 2, 6),
                   ab_odd = __builtin_shufflevector(a, b, 1, 5, 3, 7);
      const Vector cd_even = __builtin_shufflevector(c, d, 0, 4, 2, 6),
                   cd_odd = __builtin_shufflevector(c, d, 1, 5, 3, 7);
      // An unaligned store of four doubles into a record (as _mm256_storeu_pd's type is declared).
      using Row [[gnu::vector_size(4 * sizeof(double)), gnu::aligned(alignof(double)), gnu::may_alias]] = double;
      *reinterpret_cast<Row*>(out) = __builtin_shufflevector(ab_even, cd_even, 0, 1, 4, 5);
      *reinterpret_cast<Row*>(out + stride) = __builtin_shufflevector(ab_odd, cd_odd, 0, 1, 4, 5);
      *reinterpret_cast<Row*>(out + 2 * stride) = __builtin_shufflevector(ab_even, cd_even, 2, 3, 6, 7);
      *reinterpret_cast<Row*>(out + 3 * stride) = __builtin_shufflevector(ab_odd, cd_odd, 2, 3, 6, 7);
    } else if constexpr (std::is_same_v<Scalar, double> && W == 8) {
      using Half = typename Lanes<double, 4>::Vector;
      const Half low[4] = {__builtin_shufflevector(columns[0], columns[0], 0, 1, 2, 3),
                           __builtin_shufflevector(columns[1], columns[1], 0, 1, 2, 3),
                           __builtin_shufflevector(columns[2], columns[2], 0, 1, 2, 3),
                           __builtin_shufflevector(columns[3], columns[3], 0, 1, 2, 3)};
      const Half high[4] = {__builtin_shufflevector(columns[0], columns[0], 4, 5, 6, 7),
                            __builtin_shufflevector(columns[1], columns[1], 4, 5, 6, 7),
                            __builtin_shufflevector(columns[2], columns[2], 4, 5, 6, 7),
                            __builtin_shufflevector(columns[3], columns[3], 4, 5, 6, 7)};
      Lanes<double, 4>::store_rows(low, first, stride);
      Lanes<double, 4>::store_rows(high, reinterpret_cast<Scalar*>(out + 4 * stride), stride);
    } else {
      for (int k = 0; k < W; ++k)
        for (int f = 0; f < 4; ++f) {
          const Scalar v = columns[f][k];
          std::memcpy(out + std::size_t(k) * stride + std::size_t(f) * sizeof(Scalar), &v, sizeof v);
        }
    }
  }
  /// The W values from `p` on, read one by one and put together in registers: for values a caller
  /// has just written one by one (a record filled field by field), which one wide load would read
  /// while they are still on their way to memory, where store-to-load forwarding fails and the
  /// load waits for them.
  [[gnu::always_inline]] static Vector assemble(const Scalar* p) noexcept {
    return [&]<int... K>(std::integer_sequence<int, K...>) MOBARM_INLINE_LAMBDA { return Vector{p[K]...}; }
    (std::make_integer_sequence<int, W>{});
  }
  /// Writes the W values to `p` on (any alignment).
  [[gnu::always_inline]] static void store(Scalar* p, const Vector& v) noexcept { std::memcpy(p, &v, sizeof v); }
  /// `a` where `m` holds, else `b`.  On x86 a vector of 32 bytes runs only in AVX code
  /// (MOBARM_LANES_BLEND_32), where `m < 0 ? a : b` is one blend on the mask's sign bits and the
  /// bit form three instructions.  Elsewhere in bit operations: without SSE4.1 (the x86-64
  /// baseline) GCC 12 lowers the blend lane by lane with a branch per lane, and at 64 bytes the
  /// bit form is one vpternlog.  Masks are all ones or all zeros in each lane: the forms agree.
  [[gnu::always_inline]] static Vector select(const Mask& m, const Vector& a, const Vector& b) noexcept {
    if constexpr (MOBARM_LANES_BLEND_32 && sizeof(Vector) == 32) {
      return m < 0 ? a : b;
    } else {
      const Unsigned bits = (Unsigned)m;
      return (Vector)(((Unsigned)a & bits) | ((Unsigned)b & ~bits));
    }
  }
  /// True where `x` is finite: x - x is 0 exactly then (NaN for inf and NaN).
  [[gnu::always_inline]] static Mask finite(const Vector& x) noexcept { return x - x == 0; }
  // Masks are joined on their bits: GCC 12 lowers & | ~ of two comparisons' masks lane by lane (a
  // compare and a branch each) at AVX-512; through an integer vector it keeps one instruction.
  /// True where both are.
  [[gnu::always_inline]] static Mask both(const Mask& a, const Mask& b) noexcept {
    return (Mask)((Unsigned)a & (Unsigned)b);
  }
  /// True where either is.
  [[gnu::always_inline]] static Mask either(const Mask& a, const Mask& b) noexcept {
    return (Mask)((Unsigned)a | (Unsigned)b);
  }
  /// True where `m` is not.
  [[gnu::always_inline]] static Mask negate(const Mask& m) noexcept { return (Mask)(~(Unsigned)m); }
  /// True when any lane of `m` is.
  [[gnu::always_inline]] static bool any(const Mask& m) noexcept { return detail::any_lane(m); }
  /// True when every lane of `m` is.
  [[gnu::always_inline]] static bool all(const Mask& m) noexcept { return !any(negate(m)); }
  /// |x| (the sign bit cleared).
  [[gnu::always_inline]] static Vector abs(const Vector& x) noexcept {
    return (Vector)((Unsigned)x & ~kSignBit);  // vector casts reinterpret the bits
  }
  /// sqrt of every lane (GCC's vector extensions have no square root: written lane by lane, one
  /// vector instruction where errno is not kept, as in mobarm's own builds with -fno-math-errno;
  /// elsewhere a square-root instruction per lane with libm's errno path beside it).
  [[gnu::always_inline]] static Vector sqrt(const Vector& x) noexcept {
    // Built in registers: lanes stored one by one and read back as one vector stall the load
    // (store-to-load forwarding fails), which cost the batched base law a tenth of its time.
    return [&]<int... K>(std::integer_sequence<int, K...>) MOBARM_INLINE_LAMBDA { return Vector{std::sqrt(x[K])...}; }
    (std::make_integer_sequence<int, W>{});
  }
  /// std::max(a, b) lane by lane: a unless a < b (so a where either is NaN).
  [[gnu::always_inline]] static Vector max(const Vector& a, const Vector& b) noexcept { return select(a < b, b, a); }
  /// |magnitude| with the sign of `sign`.
  [[gnu::always_inline]] static Vector copysign(const Vector& magnitude, const Vector& sign) noexcept {
    return (Vector)(((Unsigned)magnitude & ~kSignBit) | ((Unsigned)sign & kSignBit));
  }
  /// 0 where |v| is below kFlushBelow, else v (flush_tiny, lane by lane).
  [[gnu::always_inline]] static Vector flush_tiny(const Vector& v) noexcept {
    // v with its bits cleared where tiny: one compare and one and-not (NaN compares false: kept).
    return (Vector)((Unsigned)v & ~(Unsigned)(abs(v) < kFlushBelow<Scalar>));
  }
  /// A compensated sum, lane by lane: adds `v` to the value `sum + compensation`, the rounding
  /// error of `sum + v` recovered exactly by Knuth's TwoSum (six additions, no comparison: the
  /// same error Neumaier's form gets by choosing its formula on the larger magnitude).
  [[gnu::always_inline]] static void compensated_add(Vector& sum, Vector& compensation, const Vector& v) noexcept {
    const Vector t = sum + v, v_part = t - sum;
    compensation += (sum - (t - v_part)) + (v - v_part);
    sum = t;
  }

  /// sin(x) and cos(x) of every lane: Cephes' reduction by pi/4 in three parts and its minimax
  /// polynomials for |x| < kReduceBelow (beyond, the reduction loses digits, and past 2^31 pi/4
  /// the octant overflows its int): there, libm's.
  [[gnu::always_inline]] static void sincos(const Vector& x, Vector& s, Vector& c) noexcept {
    // pi/4 split so that j * dp1 and j * dp2 are exact for the j this range needs.
    constexpr Scalar dp1 = Scalar(7.85398125648498535156e-1), dp2 = Scalar(3.77489470793079817668e-8),
                     dp3 = Scalar(2.69515142907905952645e-15);
    const Vector ax = abs(x);
    Int j = __builtin_convertvector(ax * Scalar(4 / std::numbers::pi), Int);
    j += j & 1;  // the octant rounded up to even
    const Vector y = __builtin_convertvector(j, Vector);
    const Vector z = ((ax - y * dp1) - y * dp2) - y * dp3;
    const Vector zz = z * z;
    const Vector sin_z =
        z + z * zz *
                (((((Scalar(1.58962301576546568060e-10) * zz + Scalar(-2.50507477628578072866e-8)) * zz +
                    Scalar(2.75573136213857245213e-6)) *
                       zz +
                   Scalar(-1.98412698295895385996e-4)) *
                      zz +
                  Scalar(8.33333333332211858878e-3)) *
                     zz +
                 Scalar(-1.66666666666666307295e-1));
    const Vector cos_z = Scalar(1) - Scalar(0.5) * zz +
                         zz * zz *
                             (((((Scalar(-1.13585365213876817300e-11) * zz + Scalar(2.08757008419747316778e-9)) * zz +
                                 Scalar(-2.75573141792967388112e-7)) *
                                    zz +
                                Scalar(2.48015872888517045348e-5)) *
                                   zz +
                               Scalar(-1.38888888888730564116e-3)) *
                                  zz +
                              Scalar(4.16666666666665929218e-2));
    // Which quarter turn (j mod 8 is 0, 2, 4 or 6) as lane masks: sine and cosine swapped in the
    // odd ones, signs flipped as bits (exactly what multiplying by -1 does, in two operations).
    const Int q = j & 7;
    const Mask swap = __builtin_convertvector(-((q >> 1) & 1), Mask);
    constexpr int kSignShift = 8 * sizeof(Scalar) - 1;
    const Unsigned sin_flip =
        ((Unsigned) __builtin_convertvector((q >> 2) & 1, Mask) << kSignShift) ^ ((Unsigned)x & kSignBit);
    const Unsigned cos_flip = (Unsigned) __builtin_convertvector(((q + 2) >> 2) & 1, Mask) << kSignShift;
    s = (Vector)((Unsigned)select(swap, cos_z, sin_z) ^ sin_flip);
    c = (Vector)((Unsigned)select(swap, sin_z, cos_z) ^ cos_flip);
    // Past the reduction's range, and for NaN and inf, libm's, lane by lane (rare: a heading
    // beyond 1e4 rad in one step means a robot spinning at 1e8 rad/s).
    if (!all(ax < kReduceBelow)) [[unlikely]] {
      for (int k = 0; k < W; ++k) {
        if (!(ax[k] < kReduceBelow)) s[k] = std::sin(x[k]), c[k] = std::cos(x[k]);
      }
    }
  }

  /// atan2(y, x) of every lane, in [-pi, pi] with the signs of zero and the quadrants of
  /// std::atan2: Cephes' atan on min(|x|, |y|) / max(|x|, |y|), reduced past 0.66 by
  /// (t - 1) / (t + 1) (one division for both ranges), then the octant and quadrant put back
  /// with pi/2 and pi in two parts.  Within a few ulp of libm's; lanes with an infinite or NaN
  /// argument are libm's.
  [[gnu::always_inline]] static Vector atan2(const Vector& y, const Vector& x) noexcept {
    constexpr Scalar kPiOver4 = Scalar(7.85398163397448309616e-1), kPiOver2 = Scalar(1.57079632679489661923),
                     kPi = Scalar(3.14159265358979323846);
    // What the rounded pi/2 misses: added after each subtraction from it.
    constexpr Scalar kMoreBits = Scalar(6.123233995736765886130e-17);
    const Vector ax = abs(x), ay = abs(y);
    const Mask steep = ay > ax;
    // Subnormal pairs scaled by a power of two (exactly) so that the range test below is exact.
    const Vector lift = select(select(steep, ay, ax) < Scalar(0x1p-100), splat(Scalar(0x1p100)), splat(1));
    const Vector small = select(steep, ax, ay) * lift, large = select(steep, ay, ax) * lift;
    const Mask reduce = small > Scalar(0.66) * large;
    const Vector num = select(reduce, small - large, small);
    const Vector den = select(reduce, small + large, select(large == Scalar(0), splat(1), large));
    const Vector t = num / den, z = t * t;
    const Vector p = (((Scalar(-8.750608600031904122785e-1) * z + Scalar(-1.615753718733365076637e1)) * z +
                       Scalar(-7.500855792314704667340e1)) *
                          z +
                      Scalar(-1.228866684490136173410e2)) *
                         z +
                     Scalar(-6.485021904942025371773e1);
    const Vector q = ((((z + Scalar(2.485846490142306297962e1)) * z + Scalar(1.650270098316988542046e2)) * z +
                       Scalar(4.328810604912902668951e2)) *
                          z +
                      Scalar(4.853903996359136964868e2)) *
                         z +
                     Scalar(1.945506571482613964425e2);
    const Vector atan_t = t + t * (z * p / q);
    Vector r = select(reduce, kPiOver4 + (atan_t + Scalar(0.5) * kMoreBits), atan_t);
    r = select(steep, (kPiOver2 - r) + kMoreBits, r);
    const Mask negative_x = ((Unsigned)x & kSignBit) != 0;
    r = select(negative_x, (kPi - r) + Scalar(2) * kMoreBits, r);
    r = copysign(r, y);
    if (!all(both(finite(x), finite(y)))) [[unlikely]] {
      for (int k = 0; k < W; ++k)
        if (!std::isfinite(x[k]) || !std::isfinite(y[k])) r[k] = std::atan2(y[k], x[k]);
    }
    return r;
  }

  /// Where sincos() stops reducing by its three-part pi/4 and asks libm.
  static constexpr Scalar kReduceBelow = Scalar(1e4);

 private:
  static constexpr Bits kSignBit = Bits(1) << (8 * sizeof(Scalar) - 1);
};

/// True when all N values from `p` on are finite: in the build's vectors, x - x == 0 joined on
/// the lanes' bits (one subtraction, one compare and one and per vector; no branch per value).
template <typename Scalar, int N>
[[nodiscard]] inline bool all_finite(const Scalar* p) noexcept {
  using L = Lanes<Scalar, build_width<Scalar>(N)>;
  static_assert(N % L::kWidth == 0, "whole vectors");
  typename L::Mask ok = L::finite(L::load(p));
  for (int k = L::kWidth; k < N; k += L::kWidth) ok = L::both(ok, L::finite(L::load(p + k)));
  return L::all(ok);
}

/// The alignment of a batched engine's columns (one value per robot): each starts on a cache line,
/// since a vector load that straddles two lines costs two, and the widest vector (AVX-512) is one.
inline constexpr std::size_t kColumnBytes = 64;

/// How many lanes of `Scalar` a kernel over a batch of `robots` runs with vectors of `bytes`: as
/// many as a vector holds, but no more than the largest power of two the batch fills (the rest is
/// run with narrower vectors).  The one lane-width rule of every batched engine.
template <typename Scalar>
[[nodiscard]] constexpr int batch_width(int bytes, int robots) noexcept {
  const int fit = bytes / int(sizeof(Scalar));
  int floor = 1;
  while (floor * 2 <= robots) floor *= 2;
  return fit < floor ? fit : floor;
}

/// `chunk.template operator()<W>(i)` for robots kFirst .. kRobots - 1, W at a time, the remainder
/// with narrower vectors (only the widths the batch's size needs are compiled): how every batched
/// engine walks its robots, W from batch_width().
template <int W, int kRobots, int kFirst = 0, class Chunk>
[[gnu::always_inline]] inline void for_chunks(Chunk&& chunk) noexcept {
  constexpr int kCount = (kRobots - kFirst) / W, kNext = kFirst + kCount * W;
  for (int i = kFirst; i < kNext; i += W) chunk.template operator()<W>(i);
  if constexpr (kNext < kRobots) for_chunks<W / 2, kRobots, kNext>(chunk);
}

namespace detail {
// The instruction levels' entry points: each a function compiled with its level's target, into
// which the kernel (always_inline, as every lane operation) is inlined, so that no wider
// instruction leaks into code the baseline runs.
template <typename Kernel>
[[gnu::noinline]] void run_at_build(Kernel& kernel) noexcept {
  kernel.template operator()<kBuildVectorBytes>();
}
#if MOBARM_LANES_X86_LEVELS
template <typename Kernel>
[[gnu::noinline, gnu::target("arch=x86-64-v3")]] void run_at_v3(Kernel& kernel) noexcept {
  kernel.template operator()<32>();
}
template <typename Kernel>
[[gnu::noinline, gnu::target("arch=x86-64-v4")]] void run_at_v4(Kernel& kernel) noexcept {
  kernel.template operator()<64>();
}
#endif
}  // namespace detail

/// Runs `kernel.template operator()<kBytes>()` with the vectors of `level` (kBytes its vector
/// width in bytes): the one place where a batched engine picks its instruction level.  The kernel
/// is a generic lambda over `int kBytes` marked MOBARM_INLINE_LAMBDA, e.g.
/// `lanes::dispatch(level, [&]<int kBytes>() MOBARM_INLINE_LAMBDA { ... })`.
template <typename Kernel>
[[gnu::always_inline]] inline void dispatch(InstructionLevel level, Kernel&& kernel) noexcept {
  switch (level) {
#if MOBARM_LANES_X86_LEVELS
    case InstructionLevel::kX86_64_V4: return detail::run_at_v4(kernel);
    case InstructionLevel::kX86_64_V3: return detail::run_at_v3(kernel);
#endif
    default: return detail::run_at_build(kernel);
  }
}

/// Whether `level` is one this build knows and this CPU runs.
[[nodiscard]] inline bool runnable(InstructionLevel level) noexcept {
  const bool known = level == InstructionLevel::kBuild || level == InstructionLevel::kX86_64_V3 ||
                     level == InstructionLevel::kX86_64_V4;
  return known && supported(level);
}

// ---------------------------------------------------------------------------------------------
// The value types every per-tick law is written over, and their operations.
//
// A law is one function template over V: one robot's Scalar (float or double: V is the scalar,
// its truth values bool), or a vector of W robots' lanes (V is Lanes<Scalar, W>::Vector, its truth
// values the lanes' masks).  The operations below take either, with the same meaning lane by
// lane, so the law's text is the same for one robot and for N:
//   - select, min, max, clamp: std::min's, std::max's and std::clamp's orders, so that a scalar
//     law computes exactly what the std:: forms compute (the exact engine stays bit for bit);
//   - abs, sqrt, flush_tiny, finite, compensated_add;
//   - sincos, cos, atan2: libm's for scalars (bit for bit what the exact engine always computed),
//     the lanes' own polynomials (above) for vectors;
//   - both, either, negate, any, all on truth values;
//   - where(mask, value, f): f on the lanes where mask holds (a rare path, e.g. an angle beyond the
//     fast reduction), f(value) for a scalar where the mask holds.
// Rare paths are written `if (any(m))`, which is an ordinary branch for a scalar: a scalar law
// costs what its hand-written form cost.
// ---------------------------------------------------------------------------------------------

/// A vector of lanes (a GCC vector of float or double): indexable, neither a class, an array nor a
/// pointer.
template <typename V>
concept LaneVector = requires(const V& v) {
  v[0];
}
&&!std::is_class_v<V> && !std::is_array_v<V> && !std::is_pointer_v<V> && !std::is_arithmetic_v<V>;

/// What a value type is: its scalar, its width, its truth values.
template <typename V>
struct ValueTraits {
  static_assert(std::is_floating_point_v<V>, "a scalar value type is a floating-point type");
  using Scalar = V;                 ///< the arithmetic type
  using Mask = bool;                ///< its truth value
  static constexpr int kWidth = 1;  ///< robots per value
};
/// A vector of lanes.
template <LaneVector V>
struct ValueTraits<V> {
  using Scalar = std::remove_cvref_t<decltype(std::declval<V>()[0])>;  ///< the arithmetic type
  static constexpr int kWidth = int(sizeof(V) / sizeof(Scalar));       ///< robots per value
  using Ops = Lanes<Scalar, kWidth>;                                   ///< its operations
  using Mask = typename Ops::Mask;                                     ///< its truth values
};
/// The scalar of a value type.
template <typename V>
using ScalarOf = typename ValueTraits<V>::Scalar;
/// The truth value of a value type.
template <typename V>
using MaskOf = typename ValueTraits<V>::Mask;

/// 1 where the build's vectors are the target's registers (x86-64, ARM NEON), 0 where GCC
/// lowers them lane by lane (a Cortex-M4F).
#if defined(__SSE2__) || defined(__ARM_NEON)
inline constexpr bool kVectorRegisters = true;
#else
inline constexpr bool kVectorRegisters = false;
#endif
/// The type of a coefficient that every lane of V shares, as a kernel over V best reads it: V
/// itself where the build has vector registers (one load, or a memory operand, where a scalar is
/// broadcast on every use), the scalar where it has none.
template <typename V>
using Coefficient = std::conditional_t<kVectorRegisters, V, ScalarOf<V>>;

/// `s` in every lane.
template <typename V>
[[gnu::always_inline]] inline V splat(ScalarOf<V> s) noexcept {
  if constexpr (LaneVector<V>)
    return ValueTraits<V>::Ops::splat(s);
  else
    return s;
}
/// `a` where `m` holds, else `b` (both evaluated).
template <typename V>
[[gnu::always_inline]] inline V select(const MaskOf<V>& m, const V& a, const V& b) noexcept {
  if constexpr (LaneVector<V>)
    return ValueTraits<V>::Ops::select(m, a, b);
  else
    return m ? a : b;
}
/// std::min(a, b): b where b < a, else a.
template <typename V>
[[gnu::always_inline]] inline V min(const V& a, const V& b) noexcept {
  return select<V>(b < a, b, a);
}
/// std::max(a, b): b where a < b, else a.
template <typename V>
[[gnu::always_inline]] inline V max(const V& a, const V& b) noexcept {
  return select<V>(a < b, b, a);
}
/// std::clamp(x, lo, hi).
template <typename V>
[[gnu::always_inline]] inline V clamp(const V& x, const V& lo, const V& hi) noexcept {
  return select<V>(x < lo, lo, select<V>(hi < x, hi, x));
}
/// |x|.
template <typename V>
[[gnu::always_inline]] inline V abs(const V& x) noexcept {
  if constexpr (LaneVector<V>)
    return ValueTraits<V>::Ops::abs(x);
  else
    return std::abs(x);
}
/// sqrt(x).
template <typename V>
[[gnu::always_inline]] inline V sqrt(const V& x) noexcept {
  if constexpr (LaneVector<V>)
    return ValueTraits<V>::Ops::sqrt(x);
  else
    return std::sqrt(x);
}
/// mobarm::norm_of at any width: the square root of the sum of squares where that sum is a normal
/// number, hypot lane by lane where it would overflow or underflow (NaN and infinity included).
template <typename V, typename... Rest>
[[gnu::always_inline]] inline V norm_of(const V& a, const Rest&... rest) noexcept {
  if constexpr (LaneVector<V>) {
    using S = ScalarOf<V>;
    using Ops = typename ValueTraits<V>::Ops;
    const V sum = ((a * a) + ... + (rest * rest));
    V out = Ops::sqrt(sum);
    const auto normal =
        Ops::both(sum < Ops::splat(std::numeric_limits<S>::max()), sum >= Ops::splat(std::numeric_limits<S>::min()));
    if (!Ops::all(normal)) [[unlikely]] {
      for (int k = 0; k < ValueTraits<V>::kWidth; ++k)
        if (!normal[k]) out[k] = std::hypot(a[k], rest[k]...);
    }
    return out;
  } else {
    return mobarm::norm_of(a, rest...);
  }
}
/// sin(x) and cos(x).
template <typename V>
[[gnu::always_inline]] inline void sincos(const V& x, V& s, V& c) noexcept {
  if constexpr (LaneVector<V>) {
    ValueTraits<V>::Ops::sincos(x, s, c);
  } else {
    s = std::sin(x);
    c = std::cos(x);
  }
}
/// sin(x).
template <typename V>
[[gnu::always_inline]] inline V sin(const V& x) noexcept {
  if constexpr (LaneVector<V>) {
    V s, c;
    ValueTraits<V>::Ops::sincos(x, s, c);
    return s;
  } else {
    return std::sin(x);
  }
}
/// cos(x).
template <typename V>
[[gnu::always_inline]] inline V cos(const V& x) noexcept {
  if constexpr (LaneVector<V>) {
    V s, c;
    ValueTraits<V>::Ops::sincos(x, s, c);
    return c;
  } else {
    return std::cos(x);
  }
}
/// atan2(y, x).
template <typename V>
[[gnu::always_inline]] inline V atan2(const V& y, const V& x) noexcept {
  if constexpr (LaneVector<V>)
    return ValueTraits<V>::Ops::atan2(y, x);
  else
    return std::atan2(y, x);
}
/// 0 where |v| < kFlushBelow, else v.
template <typename V>
[[gnu::always_inline]] inline V flush_tiny(const V& v) noexcept {
  if constexpr (LaneVector<V>)
    return ValueTraits<V>::Ops::flush_tiny(v);
  else
    return mobarm::flush_tiny(v);
}
/// True where x is finite.
template <typename V>
[[gnu::always_inline]] inline MaskOf<V> finite(const V& x) noexcept {
  if constexpr (LaneVector<V>)
    return ValueTraits<V>::Ops::finite(x);
  else
    return std::isfinite(x);
}
/// Adds `v` to `sum + compensation`, its rounding error kept (Lanes::compensated_add).
template <typename V>
[[gnu::always_inline]] inline void compensated_add(V& sum, V& compensation, const V& v) noexcept {
  const V t = sum + v, v_part = t - sum;
  compensation += (sum - (t - v_part)) + (v - v_part);
  sum = t;
}
/// True where both are.
[[gnu::always_inline]] inline bool both(bool a, bool b) noexcept { return a && b; }
/// True where either is.
[[gnu::always_inline]] inline bool either(bool a, bool b) noexcept { return a || b; }
/// True where `m` is not.
[[gnu::always_inline]] inline bool negate(bool m) noexcept { return !m; }
/// True when `m` is.
[[gnu::always_inline]] inline bool any(bool m) noexcept { return m; }
/// True when `m` is.
[[gnu::always_inline]] inline bool all(bool m) noexcept { return m; }
/// True where both are.
template <typename M>
requires(!std::is_same_v<M, bool>) [[gnu::always_inline]] inline M both(const M& a, const M& b) noexcept {
  using U [[gnu::vector_size(sizeof(M))]] = std::make_unsigned_t<std::remove_cvref_t<decltype(a[0])>>;
  return (M)((U)a & (U)b);
}
/// True where either is.
template <typename M>
requires(!std::is_same_v<M, bool>) [[gnu::always_inline]] inline M either(const M& a, const M& b) noexcept {
  using U [[gnu::vector_size(sizeof(M))]] = std::make_unsigned_t<std::remove_cvref_t<decltype(a[0])>>;
  return (M)((U)a | (U)b);
}
/// True where `m` is not.
template <typename M>
requires(!std::is_same_v<M, bool>) [[gnu::always_inline]] inline M negate(const M& m) noexcept {
  using U [[gnu::vector_size(sizeof(M))]] = std::make_unsigned_t<std::remove_cvref_t<decltype(m[0])>>;
  return (M)(~(U)m);
}
/// True when any lane of `m` is.
template <typename M>
requires(!std::is_same_v<M, bool>) [[gnu::always_inline]] inline bool any(const M& m) noexcept {
  return detail::any_lane(m);
}
/// True when every lane of `m` is.
template <typename M>
requires(!std::is_same_v<M, bool>) [[gnu::always_inline]] inline bool all(const M& m) noexcept {
  return !any(negate(m));
}
/// `value` with f(value[k]) in the lanes where `m` holds (f(value) for a scalar where `m` does):
/// a law's rare path, one lane at a time.
template <typename V, typename F>
[[gnu::always_inline]] inline V where(const MaskOf<V>& m, const V& value, F&& f) noexcept {
  if constexpr (LaneVector<V>) {
    V out = value;
    for (int k = 0; k < ValueTraits<V>::kWidth; ++k)
      if (m[k]) out[k] = f(value[k]);
    return out;
  } else {
    return m ? f(value) : value;
  }
}
/// Lane `k` of `v` (`v` itself for a scalar).
template <typename V>
[[gnu::always_inline]] inline ScalarOf<V> lane(const V& v, int k) noexcept {
  if constexpr (LaneVector<V>)
    return v[k];
  else
    return (void)k, v;
}
/// Lane `k` of `m` (`m` itself for a scalar).
template <typename M>
[[gnu::always_inline]] inline bool lane_true(const M& m, int k) noexcept {
  if constexpr (std::is_same_v<M, bool>)
    return (void)k, m;
  else
    return m[k] != 0;
}
/// `V` loaded from `p` (W values, any alignment; *p for a scalar).
template <typename V>
[[gnu::always_inline]] inline V load(const ScalarOf<V>* p) noexcept {
  if constexpr (LaneVector<V>)
    return ValueTraits<V>::Ops::load(p);
  else
    return *p;
}
/// `v` stored at `p`.
template <typename V>
[[gnu::always_inline]] inline void store(ScalarOf<V>* p, const V& v) noexcept {
  if constexpr (LaneVector<V>)
    ValueTraits<V>::Ops::store(p, v);
  else
    *p = v;
}

/// One robot's record of values (a law's gains, a plant's coefficients; Record lists its
/// members()) as a kernel over V shared by every lane reads it (Coefficient): in every lane, so
/// that each coefficient is one vector load rather than a scalar broadcast anew on every step;
/// unchanged where the build has no vector registers.
template <typename V, template <typename> class Record>
[[nodiscard]] Record<Coefficient<V>> splat_record(const Record<ScalarOf<V>>& r) noexcept {
  if constexpr (std::is_same_v<Coefficient<V>, ScalarOf<V>>) {
    return r;
  } else {
    constexpr auto from = Record<ScalarOf<V>>::members();
    constexpr auto to = Record<V>::members();
    Record<V> out;
    [&]<std::size_t... F>(std::index_sequence<F...>) { ((out.*to[F] = splat<V>(r.*from[F])), ...); }
    (std::make_index_sequence<from.size()>{});
    return out;
  }
}

/// N robots' copies of a record of values (a law's gains, a plant's coefficients), structure of
/// arrays: one column per field, one lane per robot, so that a kernel loads W robots' record as
/// Record<V>.  Record<V> lists its members once, in `static constexpr auto members()` (member
/// pointers: not the scenario's `fields(visit)` declarations, which name, bound and document a
/// parameter); the columns, set() and load() follow from it.
template <template <typename> class Record, typename Scalar, int N>
struct Columns {
  /// How many fields a record has.
  static constexpr std::size_t kFields = Record<Scalar>::members().size();
  /// One column per field.
  alignas(kColumnBytes) std::array<std::array<Scalar, N>, kFields> column{};
  /// Robot i's record.
  void set(int i, const Record<Scalar>& r) noexcept {
    constexpr auto members = Record<Scalar>::members();
    for (std::size_t f = 0; f < kFields; ++f) column[f][static_cast<std::size_t>(i)] = r.*members[f];
  }
  /// Robot i's record alone.
  [[nodiscard]] Record<Scalar> get(int i) const noexcept { return load<Scalar>(i); }
  /// The records of robots i .. i + width(V) - 1.
  template <typename V>
  [[nodiscard, gnu::always_inline]] Record<V> load(int i) const noexcept {
    // One assignment per field, unrolled at compile time: through a loop over member pointers GCC
    // keeps the record's zero-initialisation (a memset per load) in front of the stores.
    constexpr auto members = Record<V>::members();
    Record<V> r;
    [&]<std::size_t... F>(std::index_sequence<F...>) MOBARM_INLINE_LAMBDA {
      ((r.*members[F] = lanes::load<V>(column[F].data() + i)), ...);
    }
    (std::make_index_sequence<kFields>{});
    return r;
  }
};

}  // namespace mobarm::lanes
