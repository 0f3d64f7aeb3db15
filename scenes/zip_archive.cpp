#include "scenes/zip_archive.hpp"

#include <zip.h>

#include "engine/error.hpp"

namespace cow {

ZipArchive::ZipArchive(const std::filesystem::path& path) : path_(path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) throw Error(path.string(), "file not found");
  int code = 0;
  // Without ZIP_CHECKCONS (it doubles the open time): a truncated file has lost its central
  // directory and fails here anyway, and damaged member data fails its CRC in read().
  archive_ = zip_open(path.c_str(), ZIP_RDONLY, &code);
  if (archive_ == nullptr) {
    zip_error_t error;
    zip_error_init_with_code(&error, code);
    const std::string message = zip_error_strerror(&error);
    zip_error_fini(&error);
    throw Error(path.string(), "not a readable zip archive (" + message + ")");
  }
  const zip_int64_t count = zip_get_num_entries(archive_, 0);
  names_.reserve(count > 0 ? static_cast<size_t>(count) : 0);
  for (zip_int64_t i = 0; i < count; ++i) {
    const char* name = zip_get_name(archive_, static_cast<zip_uint64_t>(i), ZIP_FL_ENC_RAW);
    names_.emplace_back(name != nullptr ? name : "");
  }
}

ZipArchive::~ZipArchive() {
  if (archive_ != nullptr) zip_discard(archive_);
}

bool ZipArchive::contains(std::string_view name) const {
  std::lock_guard lock(mutex_);
  return zip_name_locate(archive_, std::string(name).c_str(), ZIP_FL_ENC_RAW) >= 0;
}

std::optional<std::string> ZipArchive::read(std::string_view name, bool ignore_case) const {
  const std::string member(name);
  std::lock_guard lock(mutex_);
  const zip_int64_t index =
      zip_name_locate(archive_, member.c_str(), ZIP_FL_ENC_RAW | (ignore_case ? ZIP_FL_NOCASE : 0));
  if (index < 0) return std::nullopt;
  zip_stat_t stat;
  zip_stat_init(&stat);
  if (zip_stat_index(archive_, static_cast<zip_uint64_t>(index), 0, &stat) != 0 ||
      (stat.valid & ZIP_STAT_SIZE) == 0) {
    throw Error(path_.string(), "cannot read the size of " + member);
  }
  zip_file_t* file = zip_fopen_index(archive_, static_cast<zip_uint64_t>(index), 0);
  if (file == nullptr) {
    throw Error(path_.string(), "cannot open " + member + " (" + zip_strerror(archive_) + ")");
  }
  std::string bytes(static_cast<size_t>(stat.size), '\0');
  zip_uint64_t done = 0;
  while (done < stat.size) {
    const zip_int64_t got = zip_fread(file, bytes.data() + done, stat.size - done);
    if (got <= 0) {
      const std::string message = got < 0 ? zip_file_strerror(file) : "unexpected end of data";
      zip_fclose(file);
      throw Error(path_.string(), "corrupt member " + member + " (" + message + ")");
    }
    done += static_cast<zip_uint64_t>(got);
  }
  // libzip checks the CRC when the stream reaches its end, so read once more to get there;
  // a longer stream than the directory says is damage too.
  char extra = 0;
  const zip_int64_t tail = zip_fread(file, &extra, 1);
  if (tail != 0) {
    const std::string message = tail < 0 ? zip_file_strerror(file) : "longer than recorded";
    zip_fclose(file);
    throw Error(path_.string(), "corrupt member " + member + " (" + message + ")");
  }
  if (zip_fclose(file) != 0) throw Error(path_.string(), "corrupt member " + member + " (bad CRC)");
  return bytes;
}

}  // namespace cow
