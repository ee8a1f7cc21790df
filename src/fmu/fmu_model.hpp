// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// The core as a co-simulation FMU, independent of the FMI version: the variables (declared once,
// from the scenario schema, the command fields and the signals), the model description written
// from them, and one instance's life (parameters, initialisation, steps, states).  fmi2.cpp and
// fmi3.cpp are thin C shims over this.
//
// Two models share the code: the plant alone (RobotPlant; inputs the wheel voltages and servo
// commands, outputs what the plant measures and the tool point) and the closed loop
// (MobileManipulator; inputs a push and the command fields of the chosen command level, outputs
// every signal).  The internal step is the scenario's dt; a communication step must be a whole
// number of them, so a run with any such step is exactly the native run.

#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "mobarm/kinematics/arm.hpp"
#include "mobarm/robot/mobile_manipulator.hpp"
#include "mobarm/robot/robot_plant.hpp"
#include "mobarm/robot/scenario.hpp"
#include "mobarm/robot/scenario_schema.hpp"

namespace mobarm::fmu {

enum class Kind : std::uint8_t { kPlant, kClosedLoop };
enum class Causality : std::uint8_t { kParameter, kInput, kOutput };
enum class Type : std::uint8_t { kFloat64, kBoolean, kString };
enum class Status : std::uint8_t { kOk, kWarning, kDiscard, kError, kFatal };

inline constexpr std::size_t kMaxInputs = 32;
inline constexpr std::size_t kMaxOutputs = 64;

/// One variable; its value reference is its position in variables() plus one (0 is time).
struct Variable {
  std::string name;
  std::string unit;
  std::string description;
  Causality causality = Causality::kParameter;
  Type type = Type::kFloat64;
  /// Parameters: the scenario field (nullptr for scenario_file and command_level) and, for a
  /// triple, which of its numbers.
  const robot::ScenarioField* field = nullptr;
  int component = 0;
  /// Inputs and outputs: the index of the value in the instance's arrays.
  std::size_t slot = 0;
  double start = 0.0;       ///< Float64 parameters and inputs
  bool start_flag = false;  ///< Boolean parameters
  std::string start_text;   ///< String parameters
};

[[nodiscard]] std::string_view model_identifier(Kind kind) noexcept;
[[nodiscard]] const std::vector<Variable>& variables(Kind kind);
/// The instantiation token (FMI 3) / GUID (FMI 2): the version and a digest of the variables, so
/// that an FMU never loads a binary with another variable list.
[[nodiscard]] const std::string& token(Kind kind);
/// modelDescription.xml for FMI `version` 2 or 3.
[[nodiscard]] std::string model_description(Kind kind, int version);
/// The kind whose token is `text`, if any.
[[nodiscard]] std::optional<Kind> kind_of_token(std::string_view text) noexcept;

/// What a state holds: everything that changes after initialisation.  No member owns heap
/// memory, so a state is copied, and serialised as its bytes (for the same FMU binary and
/// platform, as FMI allows).
struct Dynamic {
  std::optional<robot::MobileManipulator<double>> loop;
  std::optional<robot::RobotPlant<double>> plant;
  std::array<double, kMaxInputs> inputs{};
  std::array<double, kMaxOutputs> outputs{};
  std::array<double, 2> push_applied{};
  std::int64_t tick = 0;
};

class Instance {
 public:
  using Logger = std::function<void(Status, std::string_view category, const std::string& message)>;

  Instance(Kind kind, std::string name, Logger logger, bool logging_on);

  [[nodiscard]] Kind kind() const noexcept { return kind_; }
  void set_logging(bool on) noexcept { logging_on_ = on; }

  Status get_float64(const std::uint32_t* vr, std::size_t n, double* values);
  Status get_boolean(const std::uint32_t* vr, std::size_t n, bool* values);
  Status get_string(const std::uint32_t* vr, std::size_t n, const char** values);
  Status set_float64(const std::uint32_t* vr, std::size_t n, const double* values);
  Status set_boolean(const std::uint32_t* vr, std::size_t n, const bool* values);
  Status set_string(const std::uint32_t* vr, std::size_t n, const char* const* values);

  /// fmi2SetupExperiment's times (FMI 3.0 passes them to enter_initialization).
  Status setup_experiment(double start_time, bool stop_time_defined, double stop_time);
  Status enter_initialization(double start_time, bool stop_time_defined = false, double stop_time = 0.0);
  Status exit_initialization();
  Status do_step(double current_time, double step);
  Status terminate();
  Status reset();
  [[nodiscard]] double time() const noexcept;

  /// An error of the calling master (a wrong state, an unknown value reference): logged, kError.
  Status fail(const std::string& message, std::string_view category = "logStatusError");
  Status unsupported(std::string_view function);

  // FMU states: opaque handles (Dynamic objects) the master keeps, frees and may pass back.
  /// A copy of the state into *handle (reusing a state the master already holds).
  Status get_state(void** handle);
  Status set_state(const void* handle);
  static void free_state(void** handle) noexcept;
  Status serialized_size(std::size_t* size);
  Status serialize(const void* handle, unsigned char* out, std::size_t size);
  /// A new state from bytes serialize() wrote, into *handle (replacing the state it held).
  Status deserialize(const unsigned char* in, std::size_t size, void** handle);

 private:
  enum class Phase : std::uint8_t { kInstantiated, kInitialization, kStep, kTerminated, kError };
  /// The calls whose states the standards restrict (fmu_model.cpp's kAllowed says which).
  enum class Call : std::uint8_t {
    kSetupExperiment,
    kEnterInitialization,
    kExitInitialization,
    kDoStep,
    kTerminate,
    kReset,
    kGetValue,
    kSetParameter,
    kSetInput,
    kFmuState,
    kCount
  };
  /// kOk when `call` is allowed in the current state; otherwise logged ("illegal call sequence")
  /// and kError, the state unchanged.
  Status admit(Call call, std::string_view function);
  static std::string_view phase_name(Phase p) noexcept;

  const Variable* variable(std::uint32_t vr, std::string_view function);
  bool settable(const Variable& v);
  Status build();
  void update_outputs(const robot::Signals<double>* record);

  Kind kind_;
  std::string name_;
  std::array<char, kMaxInputs> input_set_{};  // inputs the master set (the others take the rest command)
  Logger logger_;
  bool logging_on_;
  Phase phase_ = Phase::kInstantiated;
  const std::vector<Variable>& variables_;
  // Parameter values as set (unset ones keep the scenario's value).
  std::vector<double> numbers_;
  std::vector<char> flags_;
  std::vector<std::string> texts_;
  std::vector<char> is_set_;
  std::vector<std::string> returned_strings_;
  robot::CommandLevel level_ = robot::CommandLevel::kScenario;
  double dt_ = 1e-4;
  double start_time_ = 0.0;
  bool stop_time_defined_ = false;
  double stop_time_ = 0.0;
  std::optional<kinematics::ArmKinematics<double>> arm_;
  Eigen::Vector3d mount_ = Eigen::Vector3d::Zero();
  Dynamic state_;
};

}  // namespace mobarm::fmu
