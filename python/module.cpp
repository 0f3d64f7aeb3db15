// The native half of the Python module `cow` (cow._core): a thin binding of run/VectorEnv. Every
// array it returns is a numpy view of an engine buffer (a table column or one of the env's own
// arrays), never a copy; each view holds a reference to the env, so a view kept after close()
// still points at live memory. cow::Error becomes cow.Error, a ValueError.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "components/action.hpp"
#include "components/actuation.hpp"
#include "components/episode.hpp"
#include "components/goal.hpp"
#include "components/map.hpp"
#include "components/observation.hpp"
#include "components/odometry.hpp"
#include "components/reward.hpp"
#include "engine/config.hpp"
#include "engine/error.hpp"
#include "engine/rng.hpp"
#include "io/episodes.hpp"
#include "io/evaluation.hpp"
#include "run/vector_env.hpp"
#include "systems/policy/learned.hpp"

namespace py = pybind11;

namespace cow::python {
namespace {

// The Python object: the env, shared with every view of its buffers.
struct EnvHandle {
  std::shared_ptr<VectorEnv> env;

  VectorEnv& get() const {
    if (!env) throw Error("VectorEnv", "is closed");
    return *env;
  }
  // The env, for reading what a step wrote: refused while a send() is in flight (the worker
  // thread is writing it).
  VectorEnv& idle() const {
    VectorEnv& e = get();
    if (e.stepping()) throw Error("VectorEnv", "a step is in flight: recv() it first");
    return e;
  }
};

// A read-only numpy array of `dtype` over `data` with `shape` (C order), whose base is a capsule
// owning a reference to the env: the buffer lives as long as the array does.
py::array view(const EnvHandle& handle, const py::dtype& dtype, const void* data,
               std::vector<py::ssize_t> shape) {
  auto* owner = new std::shared_ptr<VectorEnv>(handle.env);
  py::capsule base(owner, [](void* p) { delete static_cast<std::shared_ptr<VectorEnv>*>(p); });
  py::array a(dtype, shape, data, base);
  py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return a;
}

template <class T>
py::array view(const EnvHandle& handle, const T* data, std::vector<py::ssize_t> shape) {
  return view(handle, py::dtype::of<T>(), data, std::move(shape));
}

// The view of a table column as [B, slot shape...].
template <class T>
py::array columnView(const EnvHandle& handle, ColumnKey<T> key) {
  VectorEnv& env = handle.get();
  const ColumnInfo& info = env.table().info(key.name);
  std::vector<py::ssize_t> shape{env.numEnvs()};
  for (int64_t d : info.slot_shape) shape.push_back(d);
  return view(handle, env.table().get(key).data(), shape);
}

py::array observation(const EnvHandle& handle, const std::string& name) {
  VectorEnv& env = handle.get();
  if (name == "rgb") {
    if (!env.table().has(kRgb.name))
      throw Error("observations", "rgb: the env was made without the rgb observation");
    return columnView(handle, kRgb);
  }
  if (name == "depth") return columnView(handle, kDepth);
  if (name == "goal") return columnView(handle, kGoalIndex);
  if (name == "map") return columnView(handle, kMapOccupancy);
  if (name == "reward") return columnView(handle, kReward);
  if (name == "expert_action") return columnView(handle, kAction);
  if (name == "clip") {
    if (!env.table().has(kClipFeatures.name))
      throw Error("observations", "clip: the env was made without CLIP features");
    return columnView(handle, kClipFeatures);
  }
  if (name == "pose") return view(handle, env.poses().data(), {env.numEnvs(), 3});
  // numpy's bool is one byte, 0 or 1: the flags are exactly that.
  if (name == "terminated")
    return view(handle, py::dtype("bool"), env.terminated().data(), {env.numEnvs()});
  if (name == "truncated")
    return view(handle, py::dtype("bool"), env.truncated().data(), {env.numEnvs()});
  throw Error("observations", "unknown buffer '" + name + "'");
}

// The engine address of a buffer, for checking that a view is not a copy.
uintptr_t bufferAddress(const EnvHandle& handle, const std::string& name) {
  VectorEnv& env = handle.get();
  if (name == "pose") return reinterpret_cast<uintptr_t>(env.poses().data());
  if (name == "terminated") return reinterpret_cast<uintptr_t>(env.terminated().data());
  if (name == "truncated") return reinterpret_cast<uintptr_t>(env.truncated().data());
  static const std::vector<std::pair<std::string, std::string>> kColumns = {
      {"rgb", std::string(kRgb.name)},          {"depth", std::string(kDepth.name)},
      {"goal", std::string(kGoalIndex.name)},   {"map", std::string(kMapOccupancy.name)},
      {"reward", std::string(kReward.name)},    {"expert_action", std::string(kAction.name)},
      {"clip", std::string(kClipFeatures.name)}};
  for (const auto& [buffer, column] : kColumns) {
    if (buffer != name) continue;
    if (!env.table().has(column))
      throw Error("buffer", "'" + name + "': the env was made without that observation");
    return reinterpret_cast<uintptr_t>(env.table().data(column));
  }
  throw Error("buffer", "unknown buffer '" + name + "'");
}

py::dict endedEpisode(const EnvHandle& handle, int32_t index) {
  VectorEnv& env = handle.idle();
  if (index < 0 || index >= env.numEnvs())
    throw Error("env", std::to_string(index) + " is not an env index");
  const EndedEpisode& e = env.ended()[static_cast<size_t>(index)];
  const EpisodeResult& r = e.result;
  const bool headline_cow = env.config().headline_success == SuccessDefinition::kCow;
  // The episodes.jsonl line's fields (null distances for no path), then what training adds.
  py::dict d = py::module_::import("json").attr("loads")(toJsonLine(r));
  // "index" keys the episode's random streams (a training draw's key, not a dataset position).
  PyDict_DelItemString(d.ptr(), "index");
  d["episode_index"] = e.dataset_index;
  d["success"] = headline_cow ? r.success_cow : r.success_habitat;
  d["visited_cells"] = e.visited_cells;
  d["episode_return"] = e.episode_return;
  return d;
}

// cow.evaluate's policy: the Python function in the explorer's place, called once a tick with
// the batch's observations. They are views of the table, valid during the call only: after it
// the dict is emptied, and a view kept past the call (which would outlive the run's table) is a
// ValueError.
class PythonPolicy final : public Policy {
 public:
  PythonPolicy(py::function fn, std::vector<std::string> observations)
      : fn_(std::move(fn)), observations_(std::move(observations)) {}
  const char* name() const override { return "python"; }
  bool readsRgb() const override {
    return std::find(observations_.begin(), observations_.end(), "rgb") != observations_.end();
  }
  void addColumns(Table&) override {}
  void reset(Table&, int32_t) override {}

  int64_t act(Table& table) override {
    py::gil_scoped_acquire gil;
    const int32_t batch = table.capacity();
    const std::span<const int32_t> active = table.get(kActive);
    const std::span<const int32_t> executed = table.get(kExecutedAction);
    const std::span<const Pose> estimate = table.get(kEstimatedPose);
    poses_.resize(3 * static_cast<size_t>(batch));
    active_.resize(static_cast<size_t>(batch));
    first_.resize(static_cast<size_t>(batch));
    int64_t acting = 0;
    for (int32_t s = 0; s < batch; ++s) {
      const auto i = static_cast<size_t>(s);
      poses_[3 * i] = estimate[i].position.x;
      poses_[3 * i + 1] = estimate[i].position.z;
      poses_[3 * i + 2] = estimate[i].yaw;
      active_[i] = active[i] != 0;
      first_[i] = active[i] != 0 && executed[i] == kNoAction;
      acting += active_[i];
    }
    std::vector<std::pair<std::string, py::array>> arrays;
    const auto add = [&](const std::string& name, const py::dtype& dtype, const void* data,
                         std::vector<py::ssize_t> shape) {
      py::array a(dtype, std::move(shape), data, py::none());
      py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
      arrays.emplace_back(name, std::move(a));
    };
    const auto column = [&](const std::string& name, const auto key) {
      const ColumnInfo& info = table.info(key.name);
      std::vector<py::ssize_t> shape{batch};
      for (int64_t d : info.slot_shape) shape.push_back(d);
      using T = typename std::remove_cv_t<
          std::remove_reference_t<decltype(table.get(key))>>::element_type;
      add(name, py::dtype::of<std::remove_cv_t<T>>(), table.get(key).data(), shape);
    };
    for (const std::string& name : observations_) {
      if (name == "rgb") column(name, kRgb);
      if (name == "depth") column(name, kDepth);
      if (name == "goal") column(name, kGoalIndex);
      if (name == "map") column(name, kMapOccupancy);
      if (name == "pose") add(name, py::dtype::of<float>(), poses_.data(), {batch, 3});
    }
    add("active", py::dtype("bool"), active_.data(), {batch});
    add("episode_start", py::dtype("bool"), first_.data(), {batch});
    py::dict obs;
    for (const auto& [name, a] : arrays) obs[py::str(name)] = a;
    py::object result = fn_(obs);
    obs.clear();
    for (const auto& [name, a] : arrays)
      if (a.ref_count() > 1)
        throw Error("policy", "kept obs['" + name +
                                  "'] past its call: the observations are views of the engine's "
                                  "buffers, valid during the call only (keep a copy)");
    const py::array_t<int64_t, py::array::forcecast> actions = checkedActions(result, batch);
    const std::span<int32_t> chosen = table.get(kAction);
    for (int32_t s = 0; s < batch; ++s)
      if (active[s] != 0) chosen[s] = static_cast<int32_t>(actions.at(s));
    return acting;
  }

 private:
  // The function's result as [batch] actions in 0..3; ValueError naming what was expected.
  static py::array_t<int64_t, py::array::forcecast> checkedActions(const py::object& result,
                                                                   int32_t batch) {
    const py::array raw = py::array::ensure(result);
    if (!raw || raw.ndim() != 1 || raw.shape(0) != batch) {
      std::string got = "a " + std::string(py::str(result.get_type().attr("__name__")));
      if (raw) {
        got += " of shape (";
        for (py::ssize_t d = 0; d < raw.ndim(); ++d)
          got += (d > 0 ? ", " : "") + std::to_string(raw.shape(d));
        got += raw.ndim() == 1 ? ",)" : ")";
      }
      throw Error("policy", "must return " + std::to_string(batch) +
                                " actions (one per slot, inactive ones ignored), got " + got);
    }
    const char kind = raw.dtype().kind();
    if (kind != 'i' && kind != 'u')
      throw Error("policy",
                  "must return integer actions, got dtype " + std::string(py::str(raw.dtype())));
    py::array_t<int64_t, py::array::forcecast> actions(raw);
    for (int32_t s = 0; s < batch; ++s)
      checkAction(actions.at(s), "policy", "slot " + std::to_string(s));
    return actions;
  }

  py::function fn_;
  std::vector<std::string> observations_;
  std::vector<float> poses_;
  std::vector<uint8_t> active_, first_;
};

std::span<const int32_t> actionSpan(const py::array_t<int32_t, py::array::c_style>& actions) {
  if (actions.ndim() != 1) throw Error("actions", "expected a one-dimensional array");
  return {actions.data(), static_cast<size_t>(actions.shape(0))};
}

// The learned explorer's network as the engine runs it (systems/policy/learned.hpp), for checking
// it against torch and for running it outside the tick.
struct ExplorerNetworkHandle {
  ExplorerNetwork network;
  ExplorerScratch scratch;
  explicit ExplorerNetworkHandle(const std::string& path)
      : network(ExplorerNetwork::load(path)), scratch(network) {}
};

std::string shapeOf(const py::array& a) {
  std::string text = "(";
  for (py::ssize_t d = 0; d < a.ndim(); ++d)
    text += (d > 0 ? ", " : "") + std::to_string(a.shape(d));
  return text + (a.ndim() == 1 ? ",)" : ")");
}

using FloatArray = py::array_t<float, py::array::c_style | py::array::forcecast>;

using IntArray = py::array_t<int32_t, py::array::c_style | py::array::forcecast>;

// One tick for N slots: (logits [N, actions], value [N], new hidden [N, hidden]); at an episode
// start the slot's hidden state and previous action count as none. `goal_row` [N]: a
// navigator's goal embedding rows (None: row 0 for every slot).
py::tuple explorerStep(ExplorerNetworkHandle& h, const FloatArray& observation,
                       const IntArray& previous,
                       const py::array_t<uint8_t, py::array::c_style | py::array::forcecast>& start,
                       const FloatArray& hidden, const std::optional<IntArray>& goal_row) {
  const ExplorerNetworkConfig& c = h.network.config();
  const bool depth = c.backbone == ExplorerBackbone::kDepthCnn;
  if (observation.ndim() < 1) throw Error("observation", "expected an array with a batch axis");
  const py::ssize_t n = observation.shape(0);
  if (depth ? observation.ndim() != 3 || observation.shape(1) < 1 || observation.shape(2) < 1
            : observation.ndim() != 2 || observation.shape(1) != c.clip_dim)
    throw Error("observation", std::string(depth ? "expected depth [N, H, W]"
                                                 : "expected CLIP features [N, " +
                                                       std::to_string(c.clip_dim) + "]") +
                                   ", got shape " + shapeOf(observation));
  const auto expect = [n](const py::array& a, const char* name, py::ssize_t width) {
    const bool ok = width == 0 ? a.ndim() == 1 && a.shape(0) == n
                               : a.ndim() == 2 && a.shape(0) == n && a.shape(1) == width;
    if (!ok)
      throw Error(name, "expected shape (" + std::to_string(n) +
                            (width == 0 ? ",)" : ", " + std::to_string(width) + ")") + ", got " +
                            shapeOf(a));
  };
  expect(previous, "previous_action", 0);
  expect(start, "episode_start", 0);
  expect(hidden, "hidden", c.hidden);
  if (goal_row) {
    expect(*goal_row, "goal_row", 0);
    for (py::ssize_t i = 0; i < n; ++i)
      if (goal_row->at(i) < 0 || goal_row->at(i) > static_cast<int64_t>(c.goals.size()))
        throw Error("goal_row", "slot " + std::to_string(i) + ": " +
                                    std::to_string(goal_row->at(i)) + " is not a row of the " +
                                    std::to_string(c.goals.size() + 1) + "-row goal embedding");
  }
  for (py::ssize_t i = 0; i < n; ++i)
    if (previous.at(i) < -1 || previous.at(i) >= kExplorerPreviousActions)
      throw Error("previous_action", "slot " + std::to_string(i) + ": " +
                                         std::to_string(previous.at(i)) +
                                         " is not an action (-1: none)");
  const auto actions = static_cast<py::ssize_t>(c.actions.size());
  FloatArray logits({n, actions});
  FloatArray value({n});
  FloatArray next({n, static_cast<py::ssize_t>(c.hidden)});  // updated in place slot by slot
  std::copy(hidden.data(), hidden.data() + hidden.size(), next.mutable_data());
  const size_t per_slot = static_cast<size_t>(observation.size() / std::max<py::ssize_t>(n, 1));
  ExplorerObservation frame;
  if (depth) {
    frame.height = static_cast<int32_t>(observation.shape(1));
    frame.width = static_cast<int32_t>(observation.shape(2));
  }
  {
    py::gil_scoped_release release;
    for (py::ssize_t i = 0; i < n; ++i) {
      const auto slot = static_cast<size_t>(i);
      frame.values = {observation.data() + slot * per_slot, per_slot};
      std::span<float> state(next.mutable_data() + slot * c.hidden, static_cast<size_t>(c.hidden));
      const bool first = start.data()[i] != 0;
      if (first) std::fill(state.begin(), state.end(), 0.0f);
      frame.goal_row = goal_row ? goal_row->data()[i] : 0;
      const ExplorerOutput out =
          h.network.step(frame, first ? kNoAction : previous.data()[i], state, h.scratch);
      std::copy(out.logits.begin(), out.logits.begin() + actions,
                logits.mutable_data() + slot * static_cast<size_t>(actions));
      value.mutable_data()[i] = out.value;
    }
  }
  return py::make_tuple(logits, value, next);
}

}  // namespace

PYBIND11_MODULE(_core, m) {
  m.doc() = "The native core of cow: the batched ObjectNav engine (see cow.VectorEnv).";
  py::register_exception<Error>(m, "Error", PyExc_ValueError);

  m.def(
      "evaluate",
      [](py::function policy, const std::vector<std::string>& observations,
         const std::string& preset, const std::string& episodes, const std::string& houses,
         const std::string& out, const std::string& localizer, int32_t batch, int32_t threads,
         int32_t max_steps, int64_t limit, bool resume, bool report, int64_t video,
         const std::string& video_ids, const std::vector<std::string>& overrides,
         const std::string& furniture_dir) {
        EvaluationOptions options;
        options.preset = preset;
        options.episodes = episodes;
        options.houses = houses;
        options.out = out;
        options.localizer = localizer;
        options.explorer = "python";
        options.batch = batch;
        options.threads = threads;
        options.max_steps = max_steps;
        options.limit = limit;
        options.resume = resume;
        options.report = report;
        options.video = video;
        options.video_ids = video_ids;
        options.overrides = overrides;
        if (!furniture_dir.empty()) options.furniture_dir = furniture_dir;
        PythonPolicy python_policy(std::move(policy), observations);
        EvaluationHooks hooks;
        hooks.policy = &python_policy;
        py::gil_scoped_release release;  // the policy takes it back for its calls
        runEvaluation(options, hooks);
      },
      py::arg("policy"), py::arg("observations"), py::arg("preset"), py::arg("episodes"),
      py::arg("houses"), py::arg("out"), py::arg("localizer"), py::arg("batch"), py::arg("threads"),
      py::arg("max_steps"), py::arg("limit"), py::arg("resume"), py::arg("report"),
      py::arg("video"), py::arg("video_ids"), py::arg("overrides"), py::arg("furniture_dir"));

  py::class_<ExplorerNetworkHandle>(m, "ExplorerNetwork")
      .def(py::init<const std::string&>(), py::arg("path"))
      .def("step", &explorerStep, py::arg("observation"), py::arg("previous_action"),
           py::arg("episode_start"), py::arg("hidden"), py::arg("goal_row") = py::none(),
           "One tick for N slots: observation float32 depth [N, H, W] metres (depth-cnn) or CLIP "
           "features [N, clip_dim]; previous_action int32 [N] (-1: none); episode_start bool "
           "[N]; hidden float32 [N, hidden]; goal_row int32 [N] (a navigator's goal embedding "
           "rows, None: 0) -> (logits [N, actions], value [N], new hidden)")
      .def_property_readonly("config_json",
                             [](const ExplorerNetworkHandle& h) { return h.network.configJson(); })
      .def_property_readonly("hidden_size",
                             [](const ExplorerNetworkHandle& h) { return h.network.hiddenSize(); });

  py::class_<EnvHandle>(m, "VectorEnvCore")
      .def(py::init([](const std::string& preset, const std::string& split, int32_t num_envs,
                       const std::string& task, const std::string& episodes,
                       const std::string& houses, const std::vector<std::string>& overrides,
                       const std::string& order, const std::string& policy,
                       const std::string& furniture_dir, bool clip_features, bool rgb) {
             VectorEnvOptions options;
             options.preset = preset;
             options.split = split;
             options.num_envs = num_envs;
             options.task = rewardTaskFromString(task, "task");
             if (options.task == RewardTask::kNone)
               throw Error("task", "unknown task 'none' (known: explore, objectnav)");
             options.episodes = episodes;
             options.houses = houses;
             options.overrides = overrides;
             if (order != "sample" && order != "sequential")
               throw Error("episode_order",
                           "unknown order '" + order + "' (known: sample, sequential)");
             options.order = order == "sample" ? EpisodeOrder::kSample : EpisodeOrder::kSequential;
             options.policy = policy;
             options.furniture_dir = furniture_dir;
             options.clip_features = clip_features;
             options.rgb = rgb;
             py::gil_scoped_release release;  // may generate houses and episodes: minutes
             return EnvHandle{std::make_shared<VectorEnv>(options)};
           }),
           py::arg("preset"), py::arg("split"), py::arg("num_envs"), py::arg("task"),
           py::arg("episodes"), py::arg("houses"), py::arg("overrides"), py::arg("order"),
           py::arg("policy"), py::arg("furniture_dir"), py::arg("clip_features"), py::arg("rgb"))
      .def_property_readonly("num_envs", [](const EnvHandle& h) { return h.get().numEnvs(); })
      .def_property_readonly("goal_texts", [](const EnvHandle& h) { return h.get().goalTexts(); })
      .def_property_readonly("config_json",
                             [](const EnvHandle& h) { return toJson(h.get().config()).dump(); })
      .def_property_readonly("dataset_size",
                             [](const EnvHandle& h) { return h.get().datasetSize(); })
      .def_property_readonly("map_cell_m",
                             [](const EnvHandle& h) { return h.get().config().map_cell_m; })
      .def_property_readonly("closed", [](const EnvHandle& h) { return !h.env; })
      .def_property_readonly("stepping", [](const EnvHandle& h) { return h.get().stepping(); })
      .def_property_readonly("steps", [](const EnvHandle& h) { return h.get().steps(); })
      .def(
          "profile",
          [](const EnvHandle& h, bool reset) {
            VectorEnv& env = h.idle();
            std::string table = formatTimings(env.timings());
            if (reset) env.resetTimings();
            return table;
          },
          py::arg("reset") = false,
          "The tick's per-system breakdown (calls, wall ms, items/s, share) since the last reset")
      .def(
          "reset",
          [](const EnvHandle& h, std::optional<uint64_t> seed) {
            VectorEnv& env = h.get();
            py::gil_scoped_release release;
            env.reset(seed);
          },
          py::arg("seed") = py::none())
      .def("step",
           [](const EnvHandle& h, const py::array_t<int32_t, py::array::c_style>& actions) {
             VectorEnv& env = h.get();
             const std::span<const int32_t> a = actionSpan(actions);
             py::gil_scoped_release release;
             env.step(a);
           })
      .def("send",
           [](const EnvHandle& h, const py::array_t<int32_t, py::array::c_style>& actions) {
             // send copies the actions before it returns: the array may change afterwards.
             h.get().send(actionSpan(actions));
           })
      .def("recv",
           [](const EnvHandle& h) {
             VectorEnv& env = h.get();
             py::gil_scoped_release release;
             env.recv();
           })
      .def(
          "step_random_native",
          [](const EnvHandle& h, int64_t steps, uint64_t seed) {
            // The same steps as a Python loop of random movement actions (no STOP: episodes run
            // to the step limit), driven from C++: the baseline of the binding's overhead
            // (bench/python_vector_env.py).
            VectorEnv& env = h.get();
            py::gil_scoped_release release;
            Rng rng(seed);
            std::vector<int32_t> actions(static_cast<size_t>(env.numEnvs()));
            for (int64_t t = 0; t < steps; ++t) {
              for (int32_t& a : actions) a = static_cast<int32_t>(rng.uniformInt(1, 3));
              env.step(actions);
            }
          },
          py::arg("steps"), py::arg("seed"))
      .def("buffer", &observation, py::arg("name"),
           "A read-only numpy view of an engine buffer: rgb, depth, goal, map, pose, reward, "
           "terminated, truncated, expert_action")
      .def("buffer_address", &bufferAddress, py::arg("name"))
      .def("ended", &endedEpisode, py::arg("env"))
      .def("current_episode",
           [](const EnvHandle& h, int32_t env) {
             VectorEnv& e = h.idle();
             if (env < 0 || env >= e.numEnvs())
               throw Error("env", std::to_string(env) + " is not an env index");
             const int64_t index = e.currentEpisodes()[static_cast<size_t>(env)];
             return py::make_tuple(index,
                                   e.dataset().episodes[static_cast<size_t>(index)].episode_id);
           })
      .def("close", [](EnvHandle& h) {
        if (h.env && h.env->stepping()) {
          py::gil_scoped_release release;
          h.env->recv();
        }
        h.env.reset();
      });
}

}  // namespace cow::python
