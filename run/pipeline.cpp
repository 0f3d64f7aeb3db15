// The tick of the batched ObjectNav world, in order, in two halves. Each step names what it
// reads and writes; every system processes all active slots in one call.
// - Simulation: act executes the action the policy chose, metrics counts the step and ends the
//   episode (STOP, step limit), reward (training only) rewards it, render draws the frame at the
//   new true pose of every episode still running and sensor noise (when on) corrupts it. The
//   Evaluator finishes the ended episodes here, before the agents decide.
// - Agents: failure check and odometry judge that action from the new frame, the localizer reads
//   it, slam (when on) corrects the estimate with it, mapping folds it in, and the policy chooses
//   the next action.
// Between ticks every column of an active slot describes one instant.
#include "components/action.hpp"
#include "components/episode.hpp"
#include "components/metrics.hpp"
#include "run/world.hpp"
#include "systems/failure_check.hpp"
#include "systems/odometry.hpp"

namespace cow {

namespace {
int64_t activeSlots(const Table& table) {
  int64_t n = 0;
  for (int32_t a : table.get(kActive)) n += a != 0;
  return n;
}
}  // namespace

Pipeline makeSimulationPipeline(const TickInputs& in) {
  Pipeline p;
  p.add("act", "reads action, true pose; writes true pose, executed action, action success",
        [in](const StepContext& c) {
          actSystem(in.setup.config, in.navmeshes, in.act_scratch, c.table);
          return activeSlots(c.table);
        });
  p.add("metrics", "reads action, action success, true pose; writes path length, steps, end",
        [in](const StepContext& c) { return metricsSystem(in.setup.config.max_steps, c.table); });
  // Training only: evaluation's tick has no reward step.
  if (in.setup.reward.task != RewardTask::kNone)
    p.add("reward", "reads action, true pose, goal view points; writes reward, visited cells",
          [in](const StepContext& c) {
            return rewardSystem(in.setup.reward, in.view_points, in.act_scratch, c.table);
          });
  // An episode that just ended is not drawn again (unless the setup observes it): it is
  // finished before the agents look, and its last frame (STOP does not move) is the one it
  // stopped at.
  p.add("render", "reads true pose, scene index, end; writes rgb, depth, instance",
        [in](const StepContext& c) {
          const auto active = c.table.get(kActive);
          const auto end = c.table.get(kMetricEpisodeEnd);
          int64_t drawn = 0;
          const auto running = static_cast<int32_t>(EpisodeEnd::kRunning);
          const auto invalid = static_cast<int32_t>(EpisodeEnd::kInvalidStart);
          for (size_t s = 0; s < in.render_mask.size(); ++s) {
            const bool seen = end[s] == running || (in.setup.observe_ended && end[s] != invalid);
            in.render_mask[s] = active[s] != 0 && seen ? 1 : 0;
            drawn += in.render_mask[s];
          }
          renderSystem(in.setup.camera, in.render_scenes, c.table, in.render_mask);
          return drawn * in.setup.camera.width * in.setup.camera.height;
        });
  // Into the frames just drawn, in place: every later step sees what a real camera would give.
  if (in.sensor_noise.enabled())
    p.add("sensor_noise", "reads rgb, depth, sensor stream; writes rgb, depth (clean copies)",
          [in](const StepContext& c) {
            in.sensor_noise.run(c.table, in.render_mask);
            int64_t drawn = 0;
            for (int32_t m : in.render_mask) drawn += m;
            return drawn * in.setup.camera.width * in.setup.camera.height;
          });
  return p;
}

Pipeline makeAgentPipeline(const TickInputs& in) {
  Pipeline p;
  p.add("failure_check", "reads depth, previous depth, executed action; writes action failed",
        [in](const StepContext& c) {
          if (in.setup.failure_check) {
            failureCheckSystem(in.setup.config, c.table);
          } else {
            for (int32_t& failed : c.table.get(kActionFailed)) failed = 0;
          }
          return activeSlots(c.table);
        });
  p.add("odometry",
        "reads executed action, action failed; writes estimated pose, dead-reckoned pose",
        [in](const StepContext& c) {
          odometrySystem(in.setup.config, c.table);
          return activeSlots(c.table);
        });
  p.add("localize", "reads rgb, instance, goal index; writes saliency, localizer fired",
        [in](const StepContext& c) {
          in.localizer.localize({in.scenes, in.goals}, c.table);
          return activeSlots(c.table);
        });
  // For a learner only: CLIP's embedding of each frame drawn this tick, unless the localizer
  // wrote it from its own pass.
  if (in.clip_features != nullptr && !in.localizer.writesClipFeatures())
    p.add("clip_features", "reads rgb; writes clip features", [in](const StepContext& c) {
      return in.clip_features->run(in.setup.camera.width, in.setup.camera.height, in.render_mask,
                                   c.table);
    });
  // Corrects the dead-reckoned estimate from the frame before mapping folds the frame in.
  if (in.slam != nullptr)
    p.add("slam",
          "reads depth, saliency, estimated and dead-reckoned pose, reset request; writes "
          "estimated pose, map",
          [in](const StepContext& c) {
            in.slam->run(c.table);
            return activeSlots(c.table);
          });
  p.add("mapping", "reads depth, saliency, estimated pose, reset request; writes the slot's map",
        [in](const StepContext& c) {
          mappingSystem(in.setup.camera, in.setup.mapping, c.table);
          return activeSlots(c.table);
        });
  p.add("policy", "reads map, estimated pose, localizer fired; writes action, reset request",
        [in](const StepContext& c) { return in.policy.act(c.table); });
  return p;
}

}  // namespace cow
