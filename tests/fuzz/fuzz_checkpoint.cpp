// fuzz_checkpoint.cpp — a resume checkpoint's bytes (store/resume_checkpoint.hpp,
// core/state_archive.hpp). The input as a checkpoint file: accepted only with its header and
// checksum intact, the payload then exactly the bytes after the header. The input as a payload
// (its first byte picks the state type, the rest is that type's bytes): a state of a consistent
// shape, which then answers its queries, or InvalidInput — never a crash, a read past the input
// or an allocation larger than the input could describe.
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "brrdf/core/calibration.hpp"
#include "brrdf/core/error.hpp"
#include "brrdf/core/pair_selection.hpp"
#include "brrdf/core/pca.hpp"
#include "brrdf/core/state_archive.hpp"
#include "brrdf/core/table.hpp"
#include "brrdf/core/turntable_check.hpp"
#include "brrdf/store/resume_checkpoint.hpp"
#include "fuzz_support.hpp"

namespace {

using namespace brrdf;

/// The containers an engine's state is made of, as the engine nests them.
struct Containers {
  std::vector<std::vector<std::uint32_t>> counts;
  std::map<double, std::vector<std::uint16_t>> darks;
  std::map<std::pair<std::size_t, bool>, std::vector<double>> taken;
  std::optional<double> first;
  std::vector<bool> measured;
  Eigen::MatrixXf f;
  std::string label;
  template <class Archive>
  void visitState(Archive& a) {
    a(counts, darks, taken, first, measured, f, label);
  }
};

void decode(std::uint8_t kind, std::span<const std::uint8_t> bytes) {
  StateReader r(bytes);
  switch (kind % 7) {
    case 0: {
      BinnedTable table(3, 4);
      r(table);
      for (std::size_t p = 0; p < table.pairCount(); ++p)
        for (std::size_t b = 0; b < table.binCount(); ++b) (void)table.stats(p, b).variance();
      break;
    }
    case 1: {
      CovarianceAccumulator acc(3);
      r(acc);
      if (acc.sampleCount() > 0) (void)acc.covariance();
      acc.add(Eigen::VectorXd::Ones(static_cast<Eigen::Index>(acc.dimension())));
      (void)acc.mean();
      break;
    }
    case 2: {
      PcaModel model;
      r(model);
      if (model.dimension() > 0) (void)model.basis(model.dimension()), (void)model.residualEnergy(0);
      break;
    }
    case 3: {
      PairSelection selection;
      r(selection);
      break;
    }
    case 4: {
      FlatFieldAccumulator flat(2, 2);
      r(flat);
      (void)flat.result();
      break;
    }
    case 5: {
      Saturation saturation = Saturation::identity();
      r(saturation);
      (void)saturation.forward(1.0), (void)saturation.inverse(1.0);
      break;
    }
    default: {
      Containers c;
      r(c);
      break;
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  // As a file beside a session file of this process's own folder.
  static const std::filesystem::path session = [] {
    const auto dir = std::filesystem::temp_directory_path() / ("brrdf-fuzz-checkpoint-" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
    return dir / "session.h5";
  }();
  {
    std::ofstream out(store::checkpointPathFor(session), std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  }
  const store::CheckpointRead read = store::readCheckpoint(session);
  if (read.ok()) fuzz::require(size >= 32 && read.payload.size() == size - 32, "an accepted checkpoint's payload is the bytes after its header");
  else fuzz::require(!read.why.empty(), "a refused checkpoint says why");

  // As a payload.
  if (size == 0) return 0;
  try {
    decode(data[0], std::span<const std::uint8_t>(data + 1, size - 1));
  } catch (const InvalidInput& e) {
    const std::string what = e.what();
    fuzz::require(what.find("checkpoint") != std::string::npos, "a refused state says it is the checkpoint's: " + what);
  }
  return 0;
}
