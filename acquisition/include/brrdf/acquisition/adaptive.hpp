// adaptive.hpp — the model of the PCA-steered family (PCA_STEERED, PCA_STEERED_METERED: the
// paper's), built from the data of the basis angles while the session runs, every decision
// recorded with its evidence. OURS has its own (acquisition/src/ours.cpp).
//
// PCA_STEERED (Hullin et al. 2010, §5): every pair at the basis angles; the samples (sphere
// pixels) through the saturation x = sign(x̃)(x̃² + |x̃|) at the material's diffuse level;
// PCA; rank n = k; the greedy rule driving cond(P) toward 1 picks k pairs; the other angles
// measure those k only and f ≈ B P⁺ (f′ − f̄) + f̄ fills in the rest. If the design is unstable
// (cond > 50) more pairs are added until it is not — never garbage stored as data.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "brrdf/core/pca.hpp"
#include "brrdf/core/reconstruction.hpp"
#include "brrdf/core/spectral.hpp"
#include "brrdf/acquisition/pipeline.hpp"
#include "brrdf/acquisition/plan.hpp"

namespace brrdf::acquisition {

class AdaptivePlanner {
public:
  AdaptivePlanner(const PlanSpec& plan, const PairSet& pairs);
  AdaptivePlanner(const AdaptivePlanner& other);
  AdaptivePlanner& operator=(const AdaptivePlanner&) = delete;


  /// A basis angle's image of one pair (pixels with bins[i] < 0 are not samples).
  void addBasisImage(double deg, std::size_t pair, const PairImage& image, std::span<const std::int32_t> bins);

  /// Builds the model from the basis images and chooses the pairs; returns the decisions in
  /// words. Throws std::runtime_error when the basis holds too few samples.
  std::vector<std::string> buildModel();
  /// The pairs buildModel would choose from the basis angles complete so far (a prediction for
  /// the ETA while the basis is measured); empty when they cannot make a model yet.
  [[nodiscard]] std::vector<std::size_t> previewPairs() const;
  [[nodiscard]] bool built() const { return reconstructor_ != nullptr; }
  [[nodiscard]] const std::vector<std::size_t>& selectedPairs() const { return selected_; }
  [[nodiscard]] const PcaModel& model() const { return model_; }
  [[nodiscard]] std::size_t rank() const { return rank_; }

  /// The full sample of every pixel at a non-basis angle from the images of the selected pairs.
  /// `measureFully` is set when the angle cannot be reconstructed (too little of the sphere
  /// covered, or a model mismatch): then nothing is returned and the caller measures the rest.
  struct AngleResult {
    std::vector<std::string> decisions;
    bool measureFully = false;
    /// Per pixel (index into the image), the reconstructed values of every pair not measured.
    std::vector<std::uint32_t> pixels;
    Eigen::MatrixXf values;  ///< pixels × pairs (data domain)
  };
  [[nodiscard]] AngleResult reconstructAngle(double deg, const std::map<std::size_t, PairImage>& images,
                                             std::span<const std::int32_t> bins) const;

  /// The basis samples so far, or the model built from them (a resume checkpoint).
  template <class Archive>
  void visitState(Archive& a) {
    std::uint8_t built = reconstructor_ != nullptr;
    a(basis_, saturation_, model_, rank_, selected_, built);
    if constexpr (Archive::kReading) {
      reconstructor_.reset();
      if (built) rebuildReconstructor();
    }
  }

private:
  const PlanSpec& plan_;
  const PairSet& pairs_;
  // Basis samples: per basis angle, sampled pixels × pairs.
  struct BasisAngle {
    std::vector<std::uint32_t> pixels;
    Eigen::MatrixXf f;
    std::vector<bool> havePair;
    template <class Archive>
    void visitState(Archive& a) {
      a(pixels, f, havePair);
    }
  };
  /// The paper's design (rank n = k, unweighted P⁺) on the selected pairs.
  void rebuildReconstructor();
  std::map<double, BasisAngle> basis_;
  Saturation saturation_ = Saturation::identity();
  PcaModel model_;
  std::size_t rank_ = 0;
  std::vector<std::size_t> selected_;
  std::unique_ptr<Reconstructor> reconstructor_;
};

}  // namespace brrdf::acquisition
