// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// What a run over the controller link (host/hil_simulator.hpp) is asked and what it reports: its
// timekeeping mode, its options, why it ended and its statistics.  Host only.
#include <array>
#include <cstdint>
#include <string>
#include <string_view>

#include "mobarm/hil/protocol.hpp"
#include "mobarm/host/realtime.hpp"

namespace mobarm::host {

/// How the plant keeps time with the controller (see the file's header).
enum class HilMode : std::uint8_t { kLockstep, kWallClock };
/// The modes' names, in the enum's order (the Python and CLI spelling).
inline constexpr std::array<std::string_view, 2> kHilModeNames{"lockstep", "wall_clock"};

/// How a run over the link goes.
struct HilOptions {
  HilMode mode = HilMode::kLockstep;  ///< lockstep or wall-clock
  double timeout_s = 2.0;             ///< silence [s, wall] after which the safe state is latched
  double retry_s = 0.02;              ///< lockstep: an unanswered sensor frame is sent again after this [s, wall]
  double handshake_s = 5.0;           ///< how long the controller may take to answer the hello [s, wall]
  RealtimeOptions pacing{};           ///< wall-clock mode: the pacer's options (period_s: the scenario's dt)
};

/// Why a run over the link ended.
enum class HilEnd : std::uint8_t { kCompleted, kPortLost, kInterrupted, kRefused };
/// The ends' names, in the enum's order.
inline constexpr std::array<std::string_view, 4> kHilEndNames{"completed", "port_lost", "interrupted", "refused"};

/// What a run over the link did.
struct HilStats {
  HilEnd end = HilEnd::kCompleted;   ///< why it ended
  std::string message;               ///< the refusal's or the failure's text (empty when completed)
  std::int64_t ticks = 0;            ///< ticks stepped
  hil::LinkCounters received{};      ///< what the simulator's receiver counted (actuator frames)
  std::uint64_t sent = 0;            ///< frames sent (each resend counted once more)
  std::uint64_t resent = 0;          ///< sensor frames sent again (lockstep)
  std::uint64_t late = 0;            ///< answers to an older tick applied (wall-clock)
  std::uint64_t held = 0;            ///< ticks with no new answer, the last command held (wall-clock)
  std::int64_t safe_stop_tick = -1;  ///< the tick the safe state was latched at (-1: never)
  std::uint16_t peer_version = 0;    ///< the controller's protocol version
  double wall_s = 0;                 ///< wall time of the run [s]
  double frames_per_s = 0;           ///< actuator frames accepted per wall second
  RealtimeStats pacing{};            ///< wall-clock mode: the pacer's statistics
};

}  // namespace mobarm::host
