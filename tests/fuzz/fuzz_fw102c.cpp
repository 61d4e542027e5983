// fuzz_fw102c.cpp — the FW102C wheel driver's reply parsing: the wheel's answers are the fuzz
// input (fuzz_link.hpp); the driver opens, selects slots and reads the position back. Every
// call returns a value or an Error naming the device; an opened wheel has 6 or 12 slots and a
// position it reads back lies on the wheel.
#include "brrdf/hal/fw102c.hpp"
#include "fuzz_link.hpp"

namespace {
using brrdf::fuzz::require;

void checkError(const brrdf::hal::Error& e) { brrdf::fuzz::requireNamesDevice(e, "LED wheel"); }
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  brrdf::fuzz::Bytes input(data, size);
  const int slot = input.byte() % 14;  // on and off a 6- or 12-slot wheel
  brrdf::hal::Fw102cOptions options;
  options.replyTimeout = brrdf::hal::Milliseconds(2);
  options.resyncQuiet = brrdf::hal::Milliseconds(0);
  auto wheel = brrdf::hal::Fw102cWheel::open(std::make_unique<brrdf::fuzz::FuzzDeviceLink>(input), options);
  if (!wheel.ok()) {
    checkError(wheel.error());
    return 0;
  }
  const int slots = wheel.value()->slotCount();
  require(slots == 6 || slots == 12, "an opened wheel has 6 or 12 slots");
  for (int call = 0; call < 4 && !input.empty(); ++call) {
    if (const brrdf::hal::Status s = wheel.value()->select(slot, brrdf::hal::Milliseconds(4)); !s) checkError(s.error());
    const auto at = wheel.value()->position();
    if (at.ok()) require(at.value() >= 1 && at.value() <= slots, "a position read back lies on the wheel");
    else checkError(at.error());
  }
  return 0;
}
