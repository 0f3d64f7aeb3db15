// House specs (`cow scenes gen`'s JSON). An accepted house is written back and read again: the
// writer's output is always a house the reader takes, and it reads back to itself.
#include "fuzz/fuzz_input.hpp"
#include "scenes/house.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace cow;
  fuzz::refusedCleanly([&] {
    const HouseSpec spec = houseFromJson(std::string(fuzz::asText(data, size)), "house.json");
    const std::string written = houseToJson(spec);
    const HouseSpec again = fuzz::mustRead([&] { return houseFromJson(written, "written.json"); });
    fuzz::requireSameText(written, houseToJson(again), "a written house reads back differently");
  });
  return 0;
}
