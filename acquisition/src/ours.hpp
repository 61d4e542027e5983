// ours.hpp — OURS, the whole method (internal to acquisition/src; docs/acquisition.md).
#pragma once

#include <memory>

#include "brrdf/acquisition/strategy.hpp"

namespace brrdf::acquisition {

[[nodiscard]] std::unique_ptr<AcquisitionStrategy> makeOurs(const PlanSpec& plan, const PairSet& pairs,
                                                            const EngineConfig& config);

}  // namespace brrdf::acquisition
