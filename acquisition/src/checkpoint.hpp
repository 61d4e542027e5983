// checkpoint.hpp — what a resume checkpoint says about itself (internal to acquisition/src):
// which session, which build and rig config, and the steps its state covers (the last of them
// as the file has it). The engine uses a checkpoint only when all of it matches the session file
// it resumes; otherwise it replays the file's frames (docs/file-format.md "Resume checkpoints").
#pragma once

#include <cstdint>
#include <string>

#include "brrdf/acquisition/engine_config.hpp"
#include "brrdf/store/session_file.hpp"

namespace brrdf::acquisition {

struct CheckpointHeader {
  std::string sessionId;
  std::string build;                ///< version and commit of the build that wrote it
  std::uint64_t configDigest = 0;   ///< checkpointConfigDigest of the run that wrote it
  std::uint64_t steps = 0;          ///< the state is that after the file's first `steps` steps
  store::StepRecord last;           ///< the last of them, as the file had it

  template <class Archive>
  void visitState(Archive& a) {
    a(sessionId, build, configDigest, steps, last.step, last.pairIndex, last.turntableDeg, last.firstFrame, last.frameCount,
      last.rigTimeStartS, last.rigTimeEndS, last.samples);
  }
};

/// The build's version and commit.
[[nodiscard]] std::string checkpointBuild();

/// FNV-1a over everything of the rig and daemon config the state depends on (geometry, noise
/// model, timing, the calibration's numbers), the plan as the file has it and the frame size: a
/// checkpoint written under another config is not used.
[[nodiscard]] std::uint64_t checkpointConfigDigest(const EngineConfig& config, const store::SessionMetadata& metadata,
                                                   int tableResolution);

/// The same step, to the bit.
[[nodiscard]] bool sameStep(const store::StepRecord& a, const store::StepRecord& b);

}  // namespace brrdf::acquisition
