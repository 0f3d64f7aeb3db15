#include "dist/mpi_peers.hpp"

#include <mpi.h>

#include <algorithm>
#include <chrono>
#include <set>

#include "engine/error.hpp"
#include "engine/log.hpp"

namespace cow::dist {
namespace {

int tag(Message m) { return static_cast<int>(m); }

// A blocking receive that does not spin: MPI's own wait polls at full speed, which would take
// the core the rank's own evaluation needs.
MPI_Status waitFor(int source, Message message) {
  MPI_Status status;
  for (int ready = 0;;) {
    MPI_Iprobe(source, tag(message), MPI_COMM_WORLD, &ready, &status);
    if (ready) return status;
    std::this_thread::sleep_for(std::chrono::microseconds(50));
  }
}

std::string receiveText(const MPI_Status& status) {
  int count = 0;
  MPI_Get_count(&status, MPI_CHAR, &count);
  std::string text(static_cast<size_t>(count), '\0');
  MPI_Recv(text.data(), count, MPI_CHAR, status.MPI_SOURCE, status.MPI_TAG, MPI_COMM_WORLD,
           MPI_STATUS_IGNORE);
  return text;
}

int32_t receiveInt(const MPI_Status& status) {
  int32_t value = 0;
  MPI_Recv(&value, 1, MPI_INT32_T, status.MPI_SOURCE, status.MPI_TAG, MPI_COMM_WORLD,
           MPI_STATUS_IGNORE);
  return value;
}

}  // namespace

MpiSession::MpiSession() {
  int provided = 0;
  MPI_Init_thread(nullptr, nullptr, MPI_THREAD_SERIALIZED, &provided);
  if (provided < MPI_THREAD_SERIALIZED) {
    MPI_Finalize();
    throw Error("mpirun",
                "this MPI library does not allow calls from a second thread "
                "(MPI_THREAD_SERIALIZED), which rank 0's coordinator needs");
  }
  int rank = 0, size = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  rank_ = rank;
  size_ = size;
}

MpiSession::~MpiSession() { MPI_Finalize(); }

MpiPeers::MpiPeers(const MpiSession& session) : rank_(session.rank()), size_(session.size()) {}

MpiPeers::~MpiPeers() {
  // Rank 0 left its run without finish() (an exception the run does not catch): the others
  // are stopped and waited for, so that MPI ends in order.
  if (coordinator_.joinable()) {
    int expected = 0;
    stop_code_.compare_exchange_strong(expected, 1);
    coordinator_.join();
  }
}

std::string MpiPeers::agree(const std::string& error) {
  // Every rank's error text to rank 0, which reports each distinct one once.
  const int length = static_cast<int>(error.size());
  std::vector<int> lengths(rank_ == 0 ? static_cast<size_t>(size_) : 0);
  MPI_Gather(&length, 1, MPI_INT, lengths.data(), 1, MPI_INT, 0, MPI_COMM_WORLD);
  std::vector<int> offsets(lengths.size());
  std::string texts;
  if (rank_ == 0) {
    int total = 0;
    for (size_t r = 0; r < lengths.size(); ++r) offsets[r] = total, total += lengths[r];
    texts.resize(static_cast<size_t>(total));
  }
  MPI_Gatherv(error.data(), length, MPI_CHAR, texts.data(), lengths.data(), offsets.data(),
              MPI_CHAR, 0, MPI_COMM_WORLD);
  int failed = 0;
  std::string failures;
  if (rank_ == 0) {
    std::set<std::string> seen;
    for (size_t r = 0; r < lengths.size(); ++r) {
      if (lengths[r] == 0) continue;
      const std::string text =
          texts.substr(static_cast<size_t>(offsets[r]), static_cast<size_t>(lengths[r]));
      if (!seen.insert(text).second) continue;
      failures += (failures.empty() ? "" : "\n") + text +
                  (r == 0 ? "" : " (rank " + std::to_string(r) + ")");
    }
    failed = failures.empty() ? 0 : 1;
  }
  MPI_Bcast(&failed, 1, MPI_INT, 0, MPI_COMM_WORLD);
  if (rank_ != 0) return failed != 0 ? "failed" : "";
  return failures;
}

void MpiPeers::serve(const std::vector<int64_t>& todo, const std::vector<int32_t>& houses,
                     std::function<void(const std::string& line)> deliver) {
  COW_ASSERT(rank_ == 0);
  hand_out_ = std::make_unique<EpisodeHandOut>(todo, houses, size_);
  deliver_ = std::move(deliver);
  coordinator_ = std::thread([this] { coordinate(); });
}

std::vector<int64_t> MpiPeers::take(int32_t wanted) {
  if (rank_ == 0) {
    if (stop_code_.load() != 0) return {};
    const std::lock_guard<std::mutex> hold(hand_out_mutex_);
    return hand_out_->take(0, wanted);
  }
  MPI_Send(&wanted, 1, MPI_INT32_T, 0, tag(Message::kTake), MPI_COMM_WORLD);
  bytes_sent_ += sizeof wanted;
  const MPI_Status status = waitFor(0, Message::kChunk);
  int count = 0;
  MPI_Get_count(&status, MPI_INT64_T, &count);
  std::vector<int64_t> ids(static_cast<size_t>(count));
  MPI_Recv(ids.data(), count, MPI_INT64_T, 0, tag(Message::kChunk), MPI_COMM_WORLD,
           MPI_STATUS_IGNORE);
  return ids;
}

void MpiPeers::send(const std::string& line) {
  COW_ASSERT(rank_ != 0);
  MPI_Send(line.data(), static_cast<int>(line.size()), MPI_CHAR, 0, tag(Message::kResult),
           MPI_COMM_WORLD);
  bytes_sent_ += static_cast<int64_t>(line.size());
}

int MpiPeers::stopping() {
  if (rank_ == 0) return stop_code_.load();
  if (!stop_received_) {
    int ready = 0;
    MPI_Status status;
    MPI_Iprobe(0, tag(Message::kStop), MPI_COMM_WORLD, &ready, &status);
    if (ready) {
      received_stop_code_ = receiveInt(status);
      stop_received_ = true;
    }
  }
  return received_stop_code_;
}

std::string MpiPeers::finish(const std::string& error, int signal) {
  if (rank_ != 0) {
    if (!error.empty()) {
      MPI_Send(error.data(), static_cast<int>(error.size()), MPI_CHAR, 0, tag(Message::kFailed),
               MPI_COMM_WORLD);
      bytes_sent_ += static_cast<int64_t>(error.size());
    }
    const int64_t finished[2] = {signal, bytes_sent_ + static_cast<int64_t>(sizeof finished)};
    MPI_Send(finished, 2, MPI_INT64_T, 0, tag(Message::kFinished), MPI_COMM_WORLD);
    // Rank 0 answers every rank's end with its stop (unless it sent one before).
    if (!stop_received_) {
      received_stop_code_ = receiveInt(waitFor(0, Message::kStop));
      stop_received_ = true;
    }
    return "";
  }
  // Rank 0: its own failure or signal stops the others; then every one is waited for.
  int expected = 0;
  if (!error.empty())
    stop_code_.compare_exchange_strong(expected, kUserErrorExitCode);
  else if (signal != 0)
    stop_code_.compare_exchange_strong(expected, 128 + signal);
  if (coordinator_.joinable()) coordinator_.join();
  return first_failure_;
}

void MpiPeers::coordinate() {
  const int32_t others = size_ - 1;
  std::vector<bool> stopped(static_cast<size_t>(size_), false);
  int32_t finished_count = 0;
  int64_t bytes = 0, chunks = 0, results = 0;
  int idle_us = 20;
  const auto stop = [&](int rank, int32_t code) {
    if (stopped[static_cast<size_t>(rank)]) return;
    MPI_Send(&code, 1, MPI_INT32_T, rank, tag(Message::kStop), MPI_COMM_WORLD);
    stopped[static_cast<size_t>(rank)] = true;
    bytes += sizeof code;
  };
  const auto stopWith = [&](int code) {
    int expected = 0;
    stop_code_.compare_exchange_strong(expected, code);
  };
  while (finished_count < others) {
    if (const int code = stop_code_.load(); code != 0)
      for (int r = 1; r < size_; ++r) stop(r, code);
    int ready = 0;
    MPI_Status status;
    MPI_Iprobe(MPI_ANY_SOURCE, MPI_ANY_TAG, MPI_COMM_WORLD, &ready, &status);
    if (!ready) {
      // Idle: back off up to a millisecond, so that waiting costs the rank's own evaluation
      // next to nothing; a chunk request waits at most that long.
      std::this_thread::sleep_for(std::chrono::microseconds(idle_us));
      idle_us = std::min(idle_us * 2, 1000);
      continue;
    }
    idle_us = 20;
    const int from = status.MPI_SOURCE;
    switch (static_cast<Message>(status.MPI_TAG)) {
      case Message::kTake: {
        const int32_t wanted = receiveInt(status);
        std::vector<int64_t> ids;
        if (stop_code_.load() == 0) {
          const std::lock_guard<std::mutex> hold(hand_out_mutex_);
          ids = hand_out_->take(from, wanted);
        }
        MPI_Send(ids.data(), static_cast<int>(ids.size()), MPI_INT64_T, from, tag(Message::kChunk),
                 MPI_COMM_WORLD);
        bytes += static_cast<int64_t>(ids.size() * sizeof(int64_t));
        ++chunks;
        break;
      }
      case Message::kResult: {
        const std::string line = receiveText(status);
        try {
          deliver_(line);
          ++results;
        } catch (const Error& e) {  // the line unreadable or the log unwritable: the run stops
          if (first_failure_.empty()) first_failure_ = e.what();
          stopWith(kUserErrorExitCode);
        }
        break;
      }
      case Message::kFailed: {
        const std::string text = receiveText(status);
        if (first_failure_.empty()) first_failure_ = text + " (rank " + std::to_string(from) + ")";
        stopWith(kUserErrorExitCode);
        break;
      }
      case Message::kFinished: {
        int64_t end[2] = {0, 0};
        MPI_Recv(end, 2, MPI_INT64_T, from, tag(Message::kFinished), MPI_COMM_WORLD,
                 MPI_STATUS_IGNORE);
        // A rank interrupted on its own leaves its episodes undone: the run stops as a whole.
        if (end[0] != 0) stopWith(128 + static_cast<int>(end[0]));
        bytes += end[1];
        stop(from, stop_code_.load());
        ++finished_count;
        break;
      }
      default:
        COW_ASSERT(false);  // no other message is ever sent
    }
  }
  // What scale-out costs the network: a few hundred bytes an episode (its result line mostly).
  logInfo("ranks: " + std::to_string(size_) + "; the others ran " + std::to_string(results) +
          " episodes in " + std::to_string(chunks) + " chunks, " + std::to_string(bytes) +
          " bytes exchanged" +
          (results > 0 ? " (" + std::to_string(bytes / results) + " per episode)" : ""));
}

}  // namespace cow::dist
