// fuzz_varispec.cpp — the VariSpec driver's reply parsing: the device's answers are the fuzz
// input (fuzz_link.hpp), the driver opens, tunes and reads back. Every call returns a value or
// an Error naming the device; an opened filter's range is finite and ascending, a wavelength it
// reads back is finite, and no call outlives its reply timeout by much (the driver's loops all
// end at a deadline or at the end of the input).
#include <cmath>

#include "brrdf/hal/varispec.hpp"
#include "fuzz_link.hpp"

namespace {
using brrdf::fuzz::require;

void checkError(const brrdf::hal::Error& e) { brrdf::fuzz::requireNamesDevice(e, "detection filter"); }
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  brrdf::fuzz::Bytes input(data, size);
  const double target = 400.0 + input.byte() * 1.25;  // inside and outside a 400–720 nm filter
  brrdf::hal::VariSpecOptions options;
  options.name = "detection filter";
  // Milliseconds instead of the rig's half second: a timeout costs the fuzzer real time.
  options.replyTimeout = brrdf::hal::Milliseconds(2);
  options.initialiseTimeout = brrdf::hal::Milliseconds(4);
  options.pollInterval = brrdf::hal::Milliseconds(0);
  options.resyncQuiet = brrdf::hal::Milliseconds(0);
  auto filter = brrdf::hal::VariSpecFilter::open(std::make_unique<brrdf::fuzz::FuzzDeviceLink>(input), options);
  if (!filter.ok()) {
    checkError(filter.error());
    return 0;
  }
  const brrdf::hal::WavelengthRange range = filter.value()->range();
  require(std::isfinite(range.minNm) && std::isfinite(range.maxNm) && range.minNm < range.maxNm,
          "an opened filter's range is finite and ascending");
  for (int call = 0; call < 4 && !input.empty(); ++call) {
    if (const brrdf::hal::Status s = filter.value()->tune(target, brrdf::hal::Milliseconds(4)); !s) checkError(s.error());
    const auto nm = filter.value()->wavelengthNm();
    if (nm.ok()) require(std::isfinite(nm.value()), "a wavelength read back is finite");
    else checkError(nm.error());
  }
  return 0;
}
