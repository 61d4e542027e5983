// resume_checkpoint.hpp — a session's resume checkpoint: the run's in-memory state after some
// step, as bytes (the engine's; core/state_archive.hpp), in a file beside the session file.
//
// The checkpoint is a cache of the session file, not part of the record: the session file alone
// still rebuilds everything (the engine replays its frames), so a checkpoint that is missing,
// torn, of another build or behind the file costs time, never data. Written atomically — a
// temporary file, fsync, rename over the last one, fsync of the directory — so a kill -9 or a
// power cut at any moment leaves the previous checkpoint or the new one. docs/file-format.md "Resume checkpoints".
#pragma once

#include <condition_variable>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <thread>
#include <vector>

namespace brrdf::store {

/// "<session file>.resume".
[[nodiscard]] std::filesystem::path checkpointPathFor(const std::filesystem::path& sessionFile);

/// The payload of a session's checkpoint, or why there is none to use (no file, a bad header,
/// a checksum that does not match: the file is ignored, the engine replays). The payload is the
/// file mapped read-only (no copy: on this machine a fresh 60 MB buffer costs 0.17 s of page
/// faults alone), valid while the CheckpointRead lives.
struct CheckpointRead {
  std::shared_ptr<const void> mapping;
  std::span<const std::uint8_t> payload;
  std::string why;  ///< when there is no payload; "" when there simply is no checkpoint
  [[nodiscard]] bool ok() const { return mapping != nullptr; }
};
[[nodiscard]] CheckpointRead readCheckpoint(const std::filesystem::path& sessionFile);

/// Writes one session's checkpoints on a thread of its own, so the run thread does not wait for
/// the disk: submit() hands the bytes over and returns; a submit while a write runs replaces the
/// one waiting (only the newest matters). Errors do not throw — a checkpoint that could not be
/// written only makes a resume slower — they are kept for lastError().
class CheckpointWriter {
public:
  explicit CheckpointWriter(std::filesystem::path sessionFile);
  ~CheckpointWriter();  ///< finishes the write in progress and the one waiting
  CheckpointWriter(const CheckpointWriter&) = delete;
  CheckpointWriter& operator=(const CheckpointWriter&) = delete;

  void submit(std::vector<std::uint8_t> payload);
  /// Waits until everything submitted is on disk (or failed).
  void wait();
  /// Waits, then deletes the checkpoint (a session that is done has nothing to resume).
  void remove();
  /// The last write's error ("" when it succeeded), and the seconds it took.
  [[nodiscard]] std::string lastError() const;
  [[nodiscard]] double lastWriteS() const;
  [[nodiscard]] std::uint64_t written() const;  ///< checkpoints written so far

  /// One checkpoint written now, on the calling thread. Returns "" or what failed.
  static std::string writeNow(const std::filesystem::path& sessionFile, const std::vector<std::uint8_t>& payload);

private:
  void work();

  std::filesystem::path sessionFile_;
  mutable std::mutex mutex_;
  std::condition_variable wake_, idle_;
  std::optional<std::vector<std::uint8_t>> waiting_;
  bool busy_ = false, stop_ = false;
  std::string lastError_;
  double lastWriteS_ = 0.0;
  std::uint64_t written_ = 0;
  std::thread thread_;
};

}  // namespace brrdf::store
