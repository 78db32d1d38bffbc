// libFuzzer entry point of one target: fuzz_<VCMAP_FUZZ_TARGET> (tests/fuzz/CMakeLists.txt).
// Findings (a Finding or any exception other than a well-formed InputError, sanitizer
// reports, timeouts) end the process; libFuzzer writes the input as crash-*/timeout-*.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "tests/fuzz/fuzz_targets.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  vcmap::fuzz::run_one(vcmap::fuzz::Target::VCMAP_FUZZ_TARGET,
                       std::string_view(reinterpret_cast<const char*>(data), size));
  return 0;
}
