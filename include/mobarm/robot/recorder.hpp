// SPDX-License-Identifier: BSD-3-Clause
#pragma once
// Stores every n-th record into storage the caller provides (a static array on firmware, a
// pre-sized buffer on a host).  Never allocates; when the storage is full further records are
// counted as dropped, not written.

#include <cstddef>
#include <span>

namespace mobarm::robot {

template <class Record>
/// A sink for MobileManipulator::run that keeps every n-th record in storage the caller owns (no allocation):
/// what a firmware loop logs with.
class Recorder {
 public:
  /// Keeps ticks 0, n, 2n, ... (n = decimation, 0 is taken as 1).
  Recorder(std::span<Record> storage, std::size_t decimation) noexcept
      : storage_(storage), decimation_(decimation == 0 ? 1 : decimation) {}

  /// Offers one record (kept at ticks 0, n, 2n, ... while there is room).
  void operator()(const Record& r) noexcept {
    if (offered_++ % decimation_ != 0) return;
    if (size_ < storage_.size()) {
      storage_[size_++] = r;
    } else {
      ++dropped_;
    }
  }

  /// Records a run of `ticks` ticks needs at this decimation.
  [[nodiscard]] static constexpr std::size_t capacity_for(std::size_t ticks, std::size_t decimation) noexcept {
    const std::size_t n = decimation == 0 ? 1 : decimation;
    return (ticks + n - 1) / n;
  }

  /// The records kept.
  [[nodiscard]] std::span<const Record> records() const noexcept { return storage_.first(size_); }
  /// The number of records kept.
  [[nodiscard]] std::size_t size() const noexcept { return size_; }
  /// Records that were due but found the storage full.
  [[nodiscard]] std::size_t dropped() const noexcept { return dropped_; }
  /// True when any record was dropped.
  [[nodiscard]] bool overflowed() const noexcept { return dropped_ != 0; }
  /// Forgets every record (the storage is reused).
  void clear() noexcept { size_ = offered_ = dropped_ = 0; }

 private:
  std::span<Record> storage_;
  std::size_t decimation_;
  std::size_t size_ = 0;
  std::size_t offered_ = 0;
  std::size_t dropped_ = 0;
};

}  // namespace mobarm::robot
