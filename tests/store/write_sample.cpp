// write_sample — writes a small, known session file for tests/store/check_h5py.py.
// Usage: brrdf_store_write_sample FILE [gzip|blosc]   (FILE is replaced if it exists; default gzip)
#include <cstdint>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <string_view>
#include <vector>

#include "brrdf/store/session_file.hpp"

int main(int argc, char** argv) {
  namespace st = brrdf::store;
  const std::string_view mode = argc == 3 ? std::string_view(argv[2]) : std::string_view("gzip");
  if ((argc != 2 && argc != 3) || (mode != "gzip" && mode != "blosc")) {
    std::fprintf(stderr, "usage: %s FILE [gzip|blosc]\n", argv[0]);
    return 2;
  }
  const st::FrameCompression compression = mode == "blosc" ? st::FrameCompression::kBlosc : st::FrameCompression::kGzip;
  try {
    const std::filesystem::path file = argv[1];
    std::filesystem::remove(file);
    st::SessionMetadata m;
    m.sessionId = "sample-0001";
    m.name = "h5py sample";
    m.material = "spectralon";
    m.softwareVersion = "0.1.0";
    m.createdUtc = "2026-01-01T00:00:00Z";
    m.planJson = "{}";
    m.rigConfigToml = "[rig]\n";
    m.devices = {{"camera", "sim", "0", "1.0", "sim://camera"}};
    m.excitationNm = {450.0, 550.0, 650.0};
    m.emissionNm = {500.0, 600.0, 700.0};
    m.anglesDeg = {0.0, 30.0};
    m.tableResolution = 4;
    m.frameWidthPx = 5;
    m.frameHeightPx = 4;
    auto w = st::SessionWriter::create(file, m, {.frameCompression = compression});
    // Step 0: dark series of 2 frames; steps 1..3: one frame per pair.
    std::vector<std::uint16_t> px(20);
    std::uint64_t frame = 0;
    for (std::uint32_t i = 0; i < 2; ++i) {
      for (std::size_t k = 0; k < px.size(); ++k) px[k] = static_cast<std::uint16_t>(100 + i + k);
      frame = w.appendFrame({.step = 0, .pairIndex = -1, .exposureUs = 1000.0, .dark = true, .cameraFrameId = i,
                             .exposureSetUs = 1000.0, .cameraTemperatureC = 30.0 + 0.5 * i, .ledSlot = 6},
                            px) +
              1;
    }
    w.appendStep({.step = 0, .pairIndex = -1, .firstFrame = 0, .frameCount = 2});
    for (std::int32_t p = 0; p < 3; ++p) {
      for (std::size_t k = 0; k < px.size(); ++k) px[k] = static_cast<std::uint16_t>(1000 * (p + 1) + static_cast<int>(k));
      const std::uint64_t idx = w.appendFrame(
          {.step = static_cast<std::uint64_t>(p + 1), .pairIndex = p, .exposureUs = 2000.0, .cameraFrameId = frame,
           .exposureSetUs = 2000.0, .cameraTemperatureC = 31.0 + 0.5 * p, .illuminationNm = 450.0 + 100 * p,
           .detectionNm = 500.0 + 100 * p, .ledSlot = 1},
          px);
      w.appendStep({.step = static_cast<std::uint64_t>(p + 1), .pairIndex = p, .firstFrame = idx, .frameCount = 1,
                    .samples = 7});
      frame = idx + 1;
    }
    w.appendState({.state = 3, .rigTimeS = 1.0, .unixTimeS = 2.0, .reason = "done"});
    w.appendDecision("sample decision");
    std::printf("wrote %s\n", file.c_str());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
}
