// Episode datasets (habitat-lab's ObjectNav-v1 JSON). An accepted dataset is written back and
// read again: the writer's output is always a dataset the reader takes, and it reads back to
// itself.
#include "fuzz/fuzz_input.hpp"
#include "scenes/episodes.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace cow;
  fuzz::refusedCleanly([&] {
    const ObjectNavDataset dataset =
        objectNavDatasetFromJson(std::string(fuzz::asText(data, size)), "episodes.json");
    const std::string written = objectNavDatasetToJson(dataset);
    const ObjectNavDataset again =
        fuzz::mustRead([&] { return objectNavDatasetFromJson(written, "written.json"); });
    fuzz::requireSameText(written, objectNavDatasetToJson(again),
                          "a written dataset reads back differently");
  });
  return 0;
}
