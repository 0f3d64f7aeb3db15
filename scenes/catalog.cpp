#include "scenes/catalog.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <future>
#include <mutex>
#include <unordered_map>

#include "engine/error.hpp"
#include "engine/hash.hpp"
#include "engine/log.hpp"
#include "engine/shared_files.hpp"
#include "scenes/java_properties.hpp"
#include "scenes/model_cache.hpp"
#include "scenes/obj_model.hpp"
#include "scenes/procedural_models.hpp"
#include "scenes/zip_archive.hpp"

namespace cow {
namespace {

namespace fs = std::filesystem;

constexpr std::string_view kPluginProperties = "PluginFurnitureCatalog.properties";
constexpr std::string_view kDefaultFurniture =
    "com/eteks/sweethome3d/io/DefaultFurnitureCatalog.properties";
constexpr std::string_view kDefaultTextures =
    "com/eteks/sweethome3d/io/DefaultTexturesCatalog.properties";
constexpr std::string_view kSetupHint = "run tools/setup.sh to install the Sweet Home 3D assets";

const std::string* lookup(const JavaProperties& props, const std::string& key) {
  const auto it = props.find(key);
  return it == props.end() ? nullptr : &it->second;
}

std::string trimmed(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return std::string(s);
}

bool parseFloat(std::string_view s, float& out) {
  const std::string t = trimmed(s);
  const char* begin = t.data();
  if (!t.empty() && t[0] == '+') ++begin;
  const auto [end, ec] = std::from_chars(begin, t.data() + t.size(), out);
  return ec == std::errc() && end == t.data() + t.size() && std::isfinite(out);
}

// The numbers N of every `name#N` key, ascending: each one is an item.
std::vector<int> itemNumbers(const JavaProperties& props) {
  std::vector<int> numbers;
  for (const auto& [key, value] : props) {
    if (key.rfind("name#", 0) != 0) continue;
    int n = 0;
    const auto [end, ec] = std::from_chars(key.data() + 5, key.data() + key.size(), n);
    if (ec == std::errc() && end == key.data() + key.size()) numbers.push_back(n);
  }
  std::sort(numbers.begin(), numbers.end());
  return numbers;
}

std::string stripSlash(std::string s) {
  if (!s.empty() && s.front() == '/') s.erase(0, 1);
  return s;
}

std::string fileIdentity(const fs::path& path) {
  std::error_code ec;
  const auto size = fs::file_size(path, ec);
  const auto mtime = fs::last_write_time(path, ec).time_since_epoch().count();
  return path.filename().string() + ":" + std::to_string(size) + ":" + std::to_string(mtime) + ";";
}

}  // namespace

fs::path cowCacheDir() {
  if (const char* env = std::getenv("COW_CACHE"); env != nullptr && *env != '\0') return env;
  if (const char* env = std::getenv("XDG_CACHE_HOME"); env != nullptr && *env != '\0') {
    return fs::path(env) / "cow";
  }
  if (const char* env = std::getenv("HOME"); env != nullptr && *env != '\0') {
    return fs::path(env) / ".cache" / "cow";
  }
  return fs::temp_directory_path() / "cow";
}

struct Catalog::Impl {
  // One per catalog file; items point at their source by index.
  struct Source {
    std::string file_name;
    std::unique_ptr<ZipArchive> zip;
  };

  CatalogPaths paths;
  std::vector<Source> sources;
  std::vector<CatalogItem> items;
  std::vector<int32_t> item_source;  // [Size: items], index into sources, -1: procedural
  std::unordered_map<std::string, size_t> by_id;
  std::vector<TileTexture> textures;
  std::vector<std::string> texture_image;  // [Size: textures], member of the jar
  int32_t jar_source = -1;
  fs::path model_dir;  // cache folder of this package identity and converter version

  // Loads in flight or done, by item id; a second caller of the same id waits for the first
  // instead of parsing twice. Failures are kept too (nullptr), so they warn once.
  std::mutex mutex;  // guards the two maps below
  std::unordered_map<std::string, std::shared_future<std::shared_ptr<const Model>>> models;
  std::unordered_map<std::string, std::shared_future<std::shared_ptr<const Texture>>> images;

  fs::path cacheFile(const std::string& id) const {
    // Ids hold '#', spaces and non-ASCII letters: keep a readable safe part plus a hash.
    std::string safe;
    for (const char c : id) {
      const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                      c == '-' || c == '_' || c == '.';
      safe += ok ? c : '_';
    }
    char hash[17];
    std::snprintf(hash, sizeof(hash), "%016llx", static_cast<unsigned long long>(fnv1a(id)));
    return model_dir / (safe.substr(0, 80) + "-" + hash + ".bin");
  }

  std::shared_ptr<const Model> loadModel(size_t index) const {
    const CatalogItem& item = items[index];
    const int32_t source = item_source[index];
    if (source < 0) {
      std::optional<Model> model = proceduralModel(item);
      if (!model) return nullptr;
      return std::make_shared<const Model>(std::move(*model));
    }
    const fs::path file = cacheFile(item.id);
    const auto cached = [&]() -> std::shared_ptr<const Model> {
      std::optional<Model> model = readCachedModel(file);
      if (!model || model->item_id != item.id) return nullptr;
      return std::make_shared<const Model>(std::move(*model));
    };
    if (std::shared_ptr<const Model> model = cached()) return model;
    // A miss: one process converts the model while the others (other ranks, parallel runs)
    // wait for its file rather than convert it too.
    std::error_code ec;
    fs::create_directories(file.parent_path(), ec);
    const BuildLock converting(fs::path(file) += ".lock");
    if (std::shared_ptr<const Model> model = cached()) return model;
    try {
      Model model = loadObjModel(*sources[source].zip, item);
      writeCachedModel(file, model);
      return std::make_shared<const Model>(std::move(model));
    } catch (const Error& e) {
      logWarning(e.where() == item.id ? std::string(e.what()) : item.id + ": " + e.what());
    } catch (const std::exception& e) {
      logWarning(item.id + ": model not loaded: " + e.what());
    }
    return nullptr;
  }

  std::shared_ptr<const Texture> loadImage(size_t index) const {
    const std::string& member = texture_image[index];
    try {
      const auto bytes = sources[jar_source].zip->read(member);
      if (!bytes) {
        logWarning(textures[index].id + ": texture image " + member + " missing");
        return nullptr;
      }
      Texture texture = decodeTexture(textures[index].id, *bytes);
      if (texture.width == 0) {
        logWarning(textures[index].id + ": texture image " + member + " cannot be decoded");
        return nullptr;
      }
      return std::make_shared<const Texture>(std::move(texture));
    } catch (const Error& e) {
      logWarning(textures[index].id + ": texture not loaded: " + e.what());
    }
    return nullptr;
  }

  void addItem(CatalogItem item, int32_t source) {
    // Ids must be unique across catalogs: a clash gets a numeric suffix rather than hiding
    // an item.
    if (by_id.count(item.id) != 0) {
      const std::string base = item.id;
      for (int k = 2; by_id.count(item.id) != 0; ++k) item.id = base + "~" + std::to_string(k);
      logWarning(base + ": duplicate catalog id, renamed " + item.id);
    }
    by_id.emplace(item.id, items.size());
    items.push_back(std::move(item));
    item_source.push_back(source);
  }

  void readFurniture(const JavaProperties& props, int32_t source, const std::string& where) {
    const std::string& file_name = sources[source].file_name;
    const std::string stem = fs::path(file_name).stem().string();
    for (const int n : itemNumbers(props)) {
      const std::string suffix = std::string(1, '#').append(std::to_string(n));
      const std::string* model = lookup(props, "model" + suffix);
      if (model == nullptr) continue;  // textures and plan-only entries have no model
      CatalogItem item;
      item.catalog = file_name;
      item.name = *lookup(props, "name" + suffix);
      const std::string* id = lookup(props, "id" + suffix);
      item.id = id != nullptr && !trimmed(*id).empty() ? trimmed(*id) : stem + "#" + item.name;
      if (const std::string* v = lookup(props, "category" + suffix)) item.category = *v;
      if (const std::string* v = lookup(props, "creator" + suffix)) item.creator = *v;
      item.model = stripSlash(trimmed(*model));
      bool ok = true;
      for (const auto& [key, out] : {std::pair<const char*, float*>{"width", &item.width_cm},
                                     {"depth", &item.depth_cm},
                                     {"height", &item.height_cm}}) {
        const std::string* v = lookup(props, key + suffix);
        ok = ok && v != nullptr && parseFloat(*v, *out) && *out > 0;
      }
      if (!ok) {
        logWarning(where + ": item " + item.id + " has no valid width/depth/height, skipped");
        continue;
      }
      if (const std::string* v = lookup(props, "elevation" + suffix)) {
        if (!parseFloat(*v, item.elevation_cm)) item.elevation_cm = 0;
      }
      if (const std::string* v = lookup(props, "modelRotation" + suffix)) {
        std::array<float, 9> m{};
        size_t count = 0;
        std::string_view rest(*v);
        while (!rest.empty() && count <= 9) {
          const size_t start = rest.find_first_not_of(" \t");
          if (start == std::string_view::npos) break;
          rest.remove_prefix(start);
          const size_t stop = std::min(rest.find_first_of(" \t"), rest.size());
          float value = 0;
          if (count == 9 || !parseFloat(rest.substr(0, stop), value)) {
            count = 10;
            break;
          }
          m[count++] = value;
          rest.remove_prefix(stop);
        }
        if (count == 9) {
          item.model_rotation = m;
        } else {
          logWarning(where + ": item " + item.id + " has a malformed modelRotation, ignored");
        }
      }
      if (const std::string* v = lookup(props, "doorOrWindow" + suffix)) {
        item.door_or_window = trimmed(*v) == "true" ? 1 : 0;
      }
      if (const std::string* v = lookup(props, "movable" + suffix)) {
        item.movable = trimmed(*v) == "false" ? 0 : 1;
      }
      addItem(std::move(item), source);
    }
  }

  void readTextures(const JavaProperties& props) {
    for (const int n : itemNumbers(props)) {
      const std::string suffix = std::string(1, '#').append(std::to_string(n));
      const std::string* image = lookup(props, "image" + suffix);
      const std::string* width = lookup(props, "width" + suffix);
      const std::string* height = lookup(props, "height" + suffix);
      TileTexture texture;
      texture.name = *lookup(props, "name" + suffix);
      const std::string* id = lookup(props, "id" + suffix);
      texture.id = id != nullptr ? trimmed(*id) : "textures#" + texture.name;
      if (const std::string* v = lookup(props, "category" + suffix)) texture.category = *v;
      float w = 0, h = 0;
      if (image == nullptr || width == nullptr || height == nullptr || !parseFloat(*width, w) ||
          !parseFloat(*height, h) || w <= 0 || h <= 0) {
        logWarning(std::string(kDefaultTextures) + ": texture " + texture.id +
                   " has no image or size, skipped");
        continue;
      }
      texture.width_m = w / 100.0f;
      texture.height_m = h / 100.0f;
      textures.push_back(std::move(texture));
      texture_image.push_back(stripSlash(trimmed(*image)));
    }
  }
};

Catalog::Catalog(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
std::filesystem::path defaultApplicationJar() {
  return cowCacheDir() / "sweethome3d" / "usr" / "share" / "sweethome3d" / "sweethome3d.jar";
}

Catalog::~Catalog() = default;
Catalog::Catalog(Catalog&&) noexcept = default;
Catalog& Catalog::operator=(Catalog&&) noexcept = default;

Catalog Catalog::open(const CatalogPaths& paths) {
  auto impl = std::make_unique<Impl>();
  impl->paths = paths;
  if (impl->paths.application_jar.empty()) {
    impl->paths.application_jar = defaultApplicationJar();
  }
  if (impl->paths.cache_dir.empty()) impl->paths.cache_dir = cowCacheDir() / "models";
  const fs::path& dir = impl->paths.furniture_dir;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    throw Error(dir.string(), "furniture catalog folder not found; " + std::string(kSetupHint));
  }
  std::vector<fs::path> zips;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    if (entry.path().extension() == ".sh3f") zips.push_back(entry.path());
  }
  std::sort(zips.begin(), zips.end());
  if (zips.empty()) {
    throw Error(dir.string(),
                "no .sh3f furniture catalogs in this folder; " + std::string(kSetupHint));
  }
  const fs::path& jar = impl->paths.application_jar;
  if (!fs::is_regular_file(jar, ec)) {
    throw Error(jar.string(),
                "Sweet Home 3D application jar not found; " + std::string(kSetupHint));
  }

  std::string identity = "converter:" + std::to_string(kModelConverterVersion) + ";";
  for (const fs::path& path : zips) {
    const auto source = static_cast<int32_t>(impl->sources.size());
    impl->sources.push_back({path.filename().string(), std::make_unique<ZipArchive>(path)});
    const auto bytes = impl->sources.back().zip->read(kPluginProperties);
    if (!bytes) throw Error(path.string(), "no " + std::string(kPluginProperties) + " inside");
    impl->readFurniture(parseJavaProperties(*bytes), source, path.string());
    identity += fileIdentity(path);
  }
  impl->jar_source = static_cast<int32_t>(impl->sources.size());
  impl->sources.push_back({jar.filename().string(), std::make_unique<ZipArchive>(jar)});
  const ZipArchive& jar_zip = *impl->sources.back().zip;
  const auto furniture = jar_zip.read(kDefaultFurniture);
  if (!furniture) throw Error(jar.string(), "no " + std::string(kDefaultFurniture) + " inside");
  impl->readFurniture(parseJavaProperties(*furniture), impl->jar_source, jar.string());
  const auto textures = jar_zip.read(kDefaultTextures);
  if (!textures) throw Error(jar.string(), "no " + std::string(kDefaultTextures) + " inside");
  impl->readTextures(parseJavaProperties(*textures));
  identity += fileIdentity(jar);

  for (CatalogItem& item : proceduralItems()) impl->addItem(std::move(item), -1);

  char key[17];
  std::snprintf(key, sizeof(key), "%016llx", static_cast<unsigned long long>(fnv1a(identity)));
  impl->model_dir = impl->paths.cache_dir / key;
  return Catalog(std::move(impl));
}

const CatalogPaths& Catalog::paths() const { return impl_->paths; }

const std::vector<CatalogItem>& Catalog::items() const { return impl_->items; }

const CatalogItem* Catalog::find(std::string_view id) const {
  const auto it = impl_->by_id.find(std::string(id));
  return it == impl_->by_id.end() ? nullptr : &impl_->items[it->second];
}

const std::vector<Catalog::TileTexture>& Catalog::textures() const { return impl_->textures; }

namespace {

// Returns the value for `key`, computing it with `load` exactly once across threads.
template <typename T, typename F>
std::shared_ptr<const T> loadOnce(
    std::mutex& mutex,
    std::unordered_map<std::string, std::shared_future<std::shared_ptr<const T>>>& map,
    const std::string& key, F&& load) {
  std::promise<std::shared_ptr<const T>> promise;
  std::shared_future<std::shared_ptr<const T>> existing;
  {
    std::lock_guard lock(mutex);
    const auto it = map.find(key);
    if (it != map.end()) {
      existing = it->second;
    } else {
      map.emplace(key, promise.get_future().share());
    }
  }
  if (existing.valid()) return existing.get();
  std::shared_ptr<const T> value;
  try {
    value = load();
  } catch (...) {
    // load() reports its own failures; whatever escapes still must not leave waiters hanging.
  }
  promise.set_value(value);
  return value;
}

}  // namespace

std::shared_ptr<const Model> Catalog::model(std::string_view id) const {
  const auto it = impl_->by_id.find(std::string(id));
  if (it == impl_->by_id.end()) return nullptr;
  const size_t index = it->second;
  return loadOnce<Model>(impl_->mutex, impl_->models, it->first,
                         [&] { return impl_->loadModel(index); });
}

std::shared_ptr<const Texture> Catalog::texture(std::string_view id) const {
  for (size_t i = 0; i < impl_->textures.size(); ++i) {
    if (impl_->textures[i].id != id) continue;
    return loadOnce<Texture>(impl_->mutex, impl_->images, impl_->textures[i].id,
                             [&] { return impl_->loadImage(i); });
  }
  return nullptr;
}

}  // namespace cow
