// tests/engine/pipeline/batch_runner_test.cc
// The bulk runner against a fake per-frame function whose bytes derive from the frame id:
// outputs must be byte-identical for 1 and 2 threads, after a SIGKILL + resume, and with a
// failing frame the rest must complete and failures.json must name it. Results alive at once
// must never exceed the token count. Exact byte comparisons: no tolerance is involved.
#include "engine/pipeline/batch_runner.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <map>
#include <nlohmann/json.hpp>
#include <thread>

#include "engine/io/atomic_file.h"
#include "tests/testing/shared_data.h"

namespace ul::pipeline {
namespace {

namespace fs = std::filesystem;

uint64_t Mix(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

uint64_t FrameSeed(const FrameJob& job) {
  return Mix(std::hash<std::string>{}(job.sequence + "/" + job.frame));
}

// Deterministic bytes of a frame, 64..2111 bytes long.
std::string FakeBytes(const FrameJob& job) {
  uint64_t state = FrameSeed(job);
  std::string bytes(64 + state % 2048, '\0');
  for (char& c : bytes) {
    state = Mix(state);
    c = static_cast<char>(state & 0xFF);
  }
  return bytes;
}

std::vector<FrameJob> MakeJobs(int sequences, int frames) {
  std::vector<FrameJob> jobs;
  for (int s = 0; s < sequences; ++s) {
    for (int f = 0; f < frames; ++f) {
      char seq[8], frame[16];
      std::snprintf(seq, sizeof(seq), "%02d", s);
      std::snprintf(frame, sizeof(frame), "%06d", f);
      jobs.push_back({seq, frame, static_cast<size_t>(f),
                      std::string("/in/") + seq + "/velodyne/" + frame + ".bin", false});
    }
  }
  return jobs;
}

// Counts live payloads (moved-from ones do not count) to check the memory bound.
std::atomic<int> g_live{0};
std::atomic<int> g_max_live{0};

struct Payload {
  std::string bytes;
  uint64_t seed = 0;
  bool owns = false;
  Payload() = default;
  Payload(std::string b, uint64_t s) : bytes(std::move(b)), seed(s), owns(true) {
    const int now = ++g_live;
    int prev = g_max_live.load();
    while (now > prev && !g_max_live.compare_exchange_weak(prev, now)) {
    }
  }
  Payload(Payload&& o) noexcept : bytes(std::move(o.bytes)), seed(o.seed), owns(o.owns) {
    o.owns = false;
  }
  Payload& operator=(Payload&&) = delete;
  ~Payload() {
    if (owns) --g_live;
  }
};

// A windowed emit: each frame's second file holds the seed of the previous frame of its
// sequence, so a wrong order or a missing context frame changes the bytes.
struct WindowState {
  std::string seq;
  size_t index = 0;
  uint64_t seed = 0;
  bool valid = false;
};

FrameStages<Payload> FakeStages(std::shared_ptr<WindowState> state, int sleep_ms,
                                std::string fail_frame = "") {
  FrameStages<Payload> stages;
  stages.compute = [sleep_ms, fail_frame](const FrameJob& job) -> Result<Payload> {
    if (sleep_ms > 0) std::this_thread::sleep_for(std::chrono::milliseconds(sleep_ms));
    if (job.frame == fail_frame && job.sequence == "00") {
      return Status(ErrorCode::kCorruptData,
                    "LoadScan: '" + job.input_file + "' has 7 bytes; expected a multiple of 16");
    }
    if (job.frame == fail_frame && job.sequence == "01") throw std::runtime_error("boom");
    return Payload(FakeBytes(job), FrameSeed(job));
  };
  stages.emit = [state, fail_frame](const FrameJob& job, std::shared_ptr<Payload> p,
                                    std::span<const std::shared_ptr<Payload>> ahead)
      -> Result<FrameOutputs> {
    const bool follows =
        state->valid && state->seq == job.sequence && state->index + 1 == job.frame_index;
    const std::string prev = follows ? std::to_string(state->seed) : "none";
    state->seq = job.sequence;
    state->index = job.frame_index;
    state->seed = p->seed;
    state->valid = true;
    if (job.frame == fail_frame && job.sequence == "02") {
      return Status(ErrorCode::kInvalidArgument, "MRF: window of frame " + job.frame + " is empty");
    }
    std::string window = "prev " + prev + "\n";
    for (const auto& a : ahead) window += "ahead " + std::to_string(a->seed) + "\n";
    FrameOutputs out;
    out.files.push_back({fs::path("sequences") / job.sequence / "labels" / (job.frame + ".label"),
                         std::move(p->bytes)});
    out.files.push_back({fs::path("sequences") / job.sequence / "window" / (job.frame + ".txt"),
                         std::move(window)});
    return out;
  };
  return stages;
}

BatchOptions Options(const fs::path& out, int threads) {
  BatchOptions o;
  o.out_dir = out;
  o.threads = threads;
  o.progress = ProgressMode::kOff;
  o.context_frames = 1;
  return o;
}

// Every regular file under `dir`, relative path -> bytes.
std::map<std::string, std::string> Tree(const fs::path& dir) {
  std::map<std::string, std::string> files;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    auto bytes = io::ReadFile(e.path());
    files[fs::relative(e.path(), dir).generic_string()] = bytes.ok() ? *bytes : "<unreadable>";
  }
  return files;
}

void ExpectSameTree(const fs::path& a, const fs::path& b) {
  const auto ta = Tree(a), tb = Tree(b);
  ASSERT_EQ(ta.size(), tb.size());
  for (const auto& [path, bytes] : ta) {
    auto it = tb.find(path);
    ASSERT_TRUE(it != tb.end()) << path << " missing";
    EXPECT_TRUE(it->second == bytes) << path << " differs";
  }
}

TEST(BatchRunnerTest, OneAndTwoThreadsWriteIdenticalBytes) {
  const fs::path dir = testing::MakeTempDir("runner_threads");
  const auto jobs = MakeJobs(3, 8);
  for (int threads : {1, 2}) {
    auto summary = RunBatch<Payload>(jobs, FakeStages(std::make_shared<WindowState>(), 0),
                                     Options(dir / std::to_string(threads), threads));
    ASSERT_TRUE(summary.ok()) << summary.status().ToString();
    EXPECT_EQ(summary->processed, jobs.size());
    EXPECT_TRUE(summary->all_ok());
  }
  ExpectSameTree(dir / "1", dir / "2");
  // The windowed emit saw its predecessor: frame 1 of sequence 00 names frame 0's seed.
  auto window = io::ReadFile(dir / "2" / "sequences/00/window/000001.txt");
  ASSERT_TRUE(window.ok());
  EXPECT_EQ(*window, "prev " + std::to_string(FrameSeed(jobs[0])) + "\n");  // no look-ahead
  EXPECT_EQ(Tree(dir / "1").count("sequences/02/labels/000007.label"), 1u);
  fs::remove_all(dir);
}

TEST(BatchRunnerTest, LookaheadHandsTheNextComputedFramesToEmit) {
  const fs::path dir = testing::MakeTempDir("runner_lookahead");
  const auto jobs = MakeJobs(2, 6);  // jobs[0..5] sequence 00, jobs[6..11] sequence 01
  for (int threads : {1, 2}) {
    BatchOptions o = Options(dir / std::to_string(threads), threads);
    o.lookahead = 2;
    // Frame 000003 fails in compute in sequence 00 (and throws in 01).
    auto summary =
        RunBatch<Payload>(jobs, FakeStages(std::make_shared<WindowState>(), 1, "000003"), o);
    ASSERT_TRUE(summary.ok()) << summary.status().ToString();
    EXPECT_EQ(summary->processed, jobs.size() - 2);
  }
  ExpectSameTree(dir / "1", dir / "2");
  const auto window = [&](const char* seq, const char* frame) {
    return *io::ReadFile(dir / "2" / "sequences" / seq / "window" / (std::string(frame) + ".txt"));
  };
  const auto ahead = [&](size_t job) { return "ahead " + std::to_string(FrameSeed(jobs[job])) + "\n"; };
  EXPECT_EQ(window("00", "000000"), "prev none\n" + ahead(1) + ahead(2));
  // The failed frame is absent from the look-ahead: frame 2 sees only frame 4.
  EXPECT_EQ(window("00", "000002"),
            "prev " + std::to_string(FrameSeed(jobs[1])) + "\n" + ahead(4));
  // At the end of a sequence the look-ahead shrinks; it never crosses into the next sequence.
  EXPECT_EQ(window("00", "000004"), "prev none\n" + ahead(5));
  EXPECT_EQ(window("00", "000005"), "prev " + std::to_string(FrameSeed(jobs[4])) + "\n");
  EXPECT_EQ(window("01", "000005"), "prev " + std::to_string(FrameSeed(jobs[10])) + "\n");

  // Resume with look-ahead: a redone frame gets its later frames back as context.
  const fs::path ref = dir / "ref", work = dir / "work";
  BatchOptions o = Options(ref, 2);
  o.lookahead = 2;
  ASSERT_TRUE(RunBatch<Payload>(jobs, FakeStages(std::make_shared<WindowState>(), 0), o).ok());
  fs::copy(ref, work, fs::copy_options::recursive);
  fs::remove(DoneMarkerPath(work, jobs[2]));
  fs::remove(work / "sequences/00/window/000002.txt");
  o.out_dir = work;
  o.resume = true;
  auto resumed = RunBatch<Payload>(jobs, FakeStages(std::make_shared<WindowState>(), 0), o);
  ASSERT_TRUE(resumed.ok());
  EXPECT_EQ(resumed->processed, 1u);
  ExpectSameTree(ref, work);
  fs::remove_all(dir);
}

TEST(BatchRunnerTest, ResultsAliveNeverExceedTokens) {
  const fs::path dir = testing::MakeTempDir("runner_tokens");
  const auto jobs = MakeJobs(1, 30);
  for (int tokens : {1, 3}) {
    g_live = 0;
    g_max_live = 0;
    BatchOptions o = Options(dir / std::to_string(tokens), 2);
    o.tokens = tokens;
    auto summary = RunBatch<Payload>(jobs, FakeStages(std::make_shared<WindowState>(), 1), o);
    ASSERT_TRUE(summary.ok()) << summary.status().ToString();
    EXPECT_EQ(summary->processed, jobs.size());
    EXPECT_GE(g_max_live.load(), 1);
    EXPECT_LE(g_max_live.load(), tokens);
    EXPECT_EQ(g_live.load(), 0);
  }
  fs::remove_all(dir);
}

TEST(BatchRunnerTest, FailingFramesAreRecordedAndTheRestCompletes) {
  const fs::path dir = testing::MakeTempDir("runner_fail");
  const auto jobs = MakeJobs(3, 8);
  // Frame 000005 fails in compute with a Status (seq 00), throws (seq 01), fails in emit (02).
  auto summary = RunBatch<Payload>(jobs, FakeStages(std::make_shared<WindowState>(), 0, "000005"),
                                   Options(dir, 2));
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  EXPECT_EQ(summary->failed, 3u);
  EXPECT_EQ(summary->processed, jobs.size() - 3);
  EXPECT_FALSE(summary->all_ok());
  auto text = io::ReadFile(FailuresPath(dir));
  ASSERT_TRUE(text.ok());
  const auto j = nlohmann::json::parse(*text);
  ASSERT_EQ(j["failures"].size(), 3u);
  EXPECT_EQ(j["failed"], 3);
  EXPECT_EQ(j["failures"][0]["sequence"], "00");
  EXPECT_EQ(j["failures"][0]["frame"], "000005");
  EXPECT_EQ(j["failures"][0]["file"], "/in/00/velodyne/000005.bin");
  EXPECT_NE(j["failures"][0]["message"].get<std::string>().find("7 bytes"), std::string::npos);
  EXPECT_EQ(j["failures"][1]["sequence"], "01");
  EXPECT_EQ(j["failures"][1]["message"], "boom");
  EXPECT_EQ(j["failures"][1]["file"], "/in/01/velodyne/000005.bin");
  EXPECT_EQ(j["failures"][2]["stage"], "emit");
  for (const auto& job : jobs) {
    const bool failed = job.frame == "000005";
    EXPECT_EQ(IsFrameDone(dir, job), !failed) << job.sequence << "/" << job.frame;
    EXPECT_EQ(fs::exists(dir / "sequences" / job.sequence / "labels" / (job.frame + ".label")),
              !failed);
  }
  // A resume retries the failed frames only, and failures.json comes out the same.
  BatchOptions o = Options(dir, 1);
  o.resume = true;
  auto again = RunBatch<Payload>(jobs, FakeStages(std::make_shared<WindowState>(), 0, "000005"), o);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->skipped, jobs.size() - 3);
  EXPECT_EQ(again->failed, 3u);
  EXPECT_EQ(*io::ReadFile(FailuresPath(dir)), *text);
  fs::remove_all(dir);
}

TEST(BatchRunnerTest, ResumeRedoesFramesWhoseMarkerOrFileIsBroken) {
  const fs::path dir = testing::MakeTempDir("runner_marker");
  const auto jobs = MakeJobs(1, 6);
  ASSERT_TRUE(RunBatch<Payload>(jobs, FakeStages(std::make_shared<WindowState>(), 0),
                                Options(dir / "ref", 1))
                  .ok());
  fs::copy(dir / "ref", dir / "work", fs::copy_options::recursive);
  // A file of frame 2 truncated behind the runner's back, the marker of frame 4 removed, and a
  // stale temporary of a dead writer.
  ASSERT_TRUE(io::WriteFileAtomic(dir / "work/sequences/00/labels/000002.label", "xy").ok());
  fs::remove(DoneMarkerPath(dir / "work", jobs[4]));
  ASSERT_TRUE(
      io::WriteFileAtomic(dir / "work/sequences/00/labels/000003.label.tmp.999999999.0", "partial")
          .ok());
  EXPECT_FALSE(IsFrameDone(dir / "work", jobs[2]));
  BatchOptions o = Options(dir / "work", 2);
  o.resume = true;
  auto summary = RunBatch<Payload>(jobs, FakeStages(std::make_shared<WindowState>(), 0), o);
  ASSERT_TRUE(summary.ok());
  EXPECT_EQ(summary->skipped, 4u);
  EXPECT_EQ(summary->processed, 2u);
  ExpectSameTree(dir / "ref", dir / "work");
  fs::remove_all(dir);
}

// Frames known to be unreadable before the run (their sequence could not be opened) are
// recorded with their Status without calling compute, and the other frames are written.
TEST(BatchRunnerTest, KnownFailuresAreRecordedWithoutCompute) {
  const fs::path dir = testing::MakeTempDir("runner_known");
  const auto jobs = MakeJobs(3, 4);
  const Status bad_calib(ErrorCode::kCorruptData, "calibration '/in/01/calib.txt' has no P2 line");
  BatchOptions o = Options(dir, 2);
  for (const auto& job : jobs) {
    if (job.sequence == "01") o.known_failures[{job.sequence, job.frame}] = bad_calib;
  }
  std::atomic<int> computed_01{0};
  FrameStages<Payload> stages = FakeStages(std::make_shared<WindowState>(), 0);
  auto compute = stages.compute;
  stages.compute = [&, compute](const FrameJob& job) {
    if (job.sequence == "01") ++computed_01;
    return compute(job);
  };
  auto summary = RunBatch<Payload>(jobs, stages, o);
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  EXPECT_EQ(computed_01.load(), 0);
  EXPECT_EQ(summary->processed, 8u);
  ASSERT_EQ(summary->failed, 4u);
  for (size_t i = 0; i < 4; ++i) {
    const FrameFailure& f = summary->failures[i];
    EXPECT_EQ(f.sequence, "01");
    EXPECT_EQ(f.frame, jobs[4 + i].frame);
    EXPECT_EQ(f.file, "/in/01/calib.txt");
    EXPECT_EQ(f.message, bad_calib.ToString());
  }
  const auto j = nlohmann::json::parse(*io::ReadFile(FailuresPath(dir)));
  EXPECT_EQ(j["failed"], 4);
  for (const auto& job : jobs) EXPECT_EQ(IsFrameDone(dir, job), job.sequence != "01") << job.frame;
  // A key that is no job, or an ok Status, is a bad request.
  BatchOptions stray = Options(dir / "stray", 1);
  stray.known_failures[{"07", "000000"}] = bad_calib;
  EXPECT_EQ(RunBatch<Payload>(jobs, stages, stray).status().code(), ErrorCode::kInvalidArgument);
  stray.known_failures = {{{"00", "000000"}, Status::Ok()}};
  EXPECT_EQ(RunBatch<Payload>(jobs, stages, stray).status().code(), ErrorCode::kInvalidArgument);
  fs::remove_all(dir);
}

// Any file can sit in OUT: a temporary-looking name whose "pid" has more digits than a long
// used to throw std::out_of_range out of the run (std::stol); it is now left alone.
TEST(BatchRunnerTest, ResumeSurvivesTemporaryNamesThatAreNotPids) {
  const fs::path dir = testing::MakeTempDir("runner_odd_tmp");
  const auto jobs = MakeJobs(1, 3);
  const fs::path odd = dir / "sequences/00/labels/000001.label.tmp.123456789012345678901234567.0";
  ASSERT_TRUE(io::WriteFileAtomic(odd, "not ours").ok());
  BatchOptions o = Options(dir, 1);
  o.resume = true;
  auto summary = RunBatch<Payload>(jobs, FakeStages(std::make_shared<WindowState>(), 0), o);
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  EXPECT_EQ(summary->processed, 3u);
  EXPECT_TRUE(fs::exists(odd));
  fs::remove_all(dir);
}

// The child of the kill test: runs the slow fake job list into $UL_BATCH_CHILD_OUT. Disabled so
// it runs only when the parent test re-executes this binary for it.
TEST(BatchRunnerChild, DISABLED_Run) {
  const char* out = std::getenv("UL_BATCH_CHILD_OUT");
  ASSERT_NE(out, nullptr);
  BatchOptions o = Options(out, 2);
  o.resume = std::getenv("UL_BATCH_CHILD_RESUME") != nullptr;
  auto summary =
      RunBatch<Payload>(MakeJobs(2, 20), FakeStages(std::make_shared<WindowState>(), 15), o);
  ASSERT_TRUE(summary.ok());
}

size_t CountMarkers(const fs::path& out) {
  size_t n = 0;
  std::error_code ec;
  for (auto it = fs::recursive_directory_iterator(out / ".ul_done", ec);
       !ec && it != fs::recursive_directory_iterator(); it.increment(ec)) {
    if (it->path().extension() == ".done") ++n;
  }
  return n;
}

TEST(BatchRunnerTest, ResumeAfterSigkillIsByteIdentical) {
  const fs::path dir = testing::MakeTempDir("runner_kill");
  const auto jobs = MakeJobs(2, 20);
  ASSERT_TRUE(RunBatch<Payload>(jobs, FakeStages(std::make_shared<WindowState>(), 0),
                                Options(dir / "ref", 2))
                  .ok());
  const fs::path work = dir / "work";
  // A fresh process (exec, not a bare fork: TBB's threads do not survive fork) killed midway.
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    ::setenv("UL_BATCH_CHILD_OUT", work.c_str(), 1);
    ::execl("/proc/self/exe", "ul_tests", "--gtest_also_run_disabled_tests",
            "--gtest_filter=BatchRunnerChild.DISABLED_Run", static_cast<char*>(nullptr));
    ::_exit(127);
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (CountMarkers(work) < 12 && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  ::kill(child, SIGKILL);
  int wstatus = 0;
  ::waitpid(child, &wstatus, 0);
  ASSERT_TRUE(WIFSIGNALED(wstatus)) << "the child finished before it was killed";
  const size_t done_before = CountMarkers(work);
  EXPECT_GE(done_before, 12u);
  EXPECT_LT(done_before, jobs.size());

  BatchOptions o = Options(work, 2);
  o.resume = true;
  auto summary = RunBatch<Payload>(jobs, FakeStages(std::make_shared<WindowState>(), 0), o);
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  EXPECT_GE(summary->skipped, done_before);
  EXPECT_EQ(summary->skipped + summary->processed, jobs.size());
  ExpectSameTree(dir / "ref", work);
  fs::remove_all(dir);
}

TEST(BatchRunnerTest, ProgressLinesPlainAndTerminal) {
  const fs::path dir = testing::MakeTempDir("runner_progress");
  const auto jobs = MakeJobs(1, 20);
  for (ProgressMode mode : {ProgressMode::kPlain, ProgressMode::kTerminal}) {
    std::FILE* stream = std::tmpfile();
    ASSERT_NE(stream, nullptr);
    BatchOptions o = Options(dir / (mode == ProgressMode::kPlain ? "plain" : "tty"), 1);
    o.progress = mode;
    o.progress_stream = stream;
    o.progress_label = "label";
    ASSERT_TRUE(RunBatch<Payload>(jobs, FakeStages(std::make_shared<WindowState>(), 0), o).ok());
    std::rewind(stream);
    std::string text;
    char buf[512];
    while (size_t n = std::fread(buf, 1, sizeof(buf), stream)) text.append(buf, n);
    std::fclose(stream);
    EXPECT_NE(text.find("label: 20/20 done (0 skipped, 0 failed)"), std::string::npos) << text;
    EXPECT_NE(text.find("elapsed"), std::string::npos);
    if (mode == ProgressMode::kPlain) {
      // Every 10% of 20 frames: lines at 2, 4, ..., 20 plus the final one.
      EXPECT_EQ(text.find('\r'), std::string::npos);
      EXPECT_NE(text.find("label: 2/20 done"), std::string::npos) << text;
      EXPECT_NE(text.find("ETA"), std::string::npos);
    } else {
      EXPECT_NE(text.find('\r'), std::string::npos);
    }
  }
  fs::remove_all(dir);
}

TEST(BatchRunnerTest, BadRequestsAreRejected) {
  const auto jobs = MakeJobs(1, 2);
  BatchOptions o;
  auto no_out = RunBatch<Payload>(jobs, FakeStages(std::make_shared<WindowState>(), 0), o);
  EXPECT_EQ(no_out.status().code(), ErrorCode::kInvalidArgument);
  o = Options(testing::MakeTempDir("runner_bad"), -1);
  auto bad_threads = RunBatch<Payload>(jobs, FakeStages(std::make_shared<WindowState>(), 0), o);
  EXPECT_EQ(bad_threads.status().code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(bad_threads.status().message().find("threads -1"), std::string::npos);
  auto twice = MakeJobs(1, 2);
  twice.push_back(twice[0]);
  o.threads = 1;
  auto dup = RunBatch<Payload>(twice, FakeStages(std::make_shared<WindowState>(), 0), o);
  EXPECT_EQ(dup.status().code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(dup.status().message().find("listed twice"), std::string::npos);
  fs::remove_all(o.out_dir);
}

TEST(BatchRunnerTest, UnwritableOutputStopsTheRun) {
  const fs::path dir = testing::MakeTempDir("runner_unwritable");
  // "sequences" is a file, so no output folder can be created under it: a disk-full-like fault
  // that would fail every frame, so the run stops with the write error.
  ASSERT_TRUE(io::WriteFileAtomic(dir / "sequences", "not a folder").ok());
  auto summary = RunBatch<Payload>(MakeJobs(1, 6), FakeStages(std::make_shared<WindowState>(), 0),
                                   Options(dir, 2));
  ASSERT_FALSE(summary.ok());
  EXPECT_EQ(summary.status().code(), ErrorCode::kIoError);
  EXPECT_NE(summary.status().message().find("sequences"), std::string::npos);
  // A relative path escaping is the frame's fault, not the disk's: recorded, run goes on.
  auto bad_path = RunBatch(
      MakeJobs(1, 3),
      [&](const FrameJob& job) -> Result<FrameOutputs> {
        FrameOutputs out;
        out.files.push_back(
            {job.frame == "000001" ? fs::path("/abs/x") : fs::path("ok") / job.frame, "x"});
        return out;
      },
      Options(dir / "second", 1));
  ASSERT_TRUE(bad_path.ok());
  EXPECT_EQ(bad_path->failed, 1u);
  EXPECT_EQ(bad_path->processed, 2u);
  fs::remove_all(dir);
}

TEST(BatchRunnerTest, SimpleFormWritesEachFrame) {
  const fs::path dir = testing::MakeTempDir("runner_simple");
  const auto jobs = MakeJobs(2, 3);
  auto summary = RunBatch(
      jobs,
      [](const FrameJob& job) -> Result<FrameOutputs> {
        FrameOutputs out;
        out.files.push_back({fs::path(job.sequence) / (job.frame + ".bin"), FakeBytes(job)});
        return out;
      },
      Options(dir, 2));
  ASSERT_TRUE(summary.ok());
  for (const auto& job : jobs) {
    auto bytes = io::ReadFile(dir / job.sequence / (job.frame + ".bin"));
    ASSERT_TRUE(bytes.ok());
    EXPECT_EQ(*bytes, FakeBytes(job));
  }
  fs::remove_all(dir);
}

// The run key (what made the outputs: `urbanlabel label`'s model and settings): a resume skips
// only frames done with the same key; a frame done with another key is made again after its
// old files are removed, also those this run does not write, and also when it then fails.
TEST(BatchRunnerTest, RunKeyDecidesWhatIsDoneAndOtherRunsOutputsAreReplaced) {
  const fs::path dir = testing::MakeTempDir("runner_key");
  const auto jobs = MakeJobs(1, 4);
  const auto per_frame = [](bool overlay, std::string fail_frame) {
    return [overlay, fail_frame](const FrameJob& job) -> Result<FrameOutputs> {
      if (job.frame == fail_frame) return Status(ErrorCode::kCorruptData, "bad scan");
      FrameOutputs out;
      out.files.push_back({fs::path("sequences") / job.sequence / "labels" / (job.frame + ".label"),
                           FakeBytes(job) + (overlay ? "a" : "b")});
      if (overlay) {
        out.files.push_back({fs::path("sequences") / job.sequence / "overlays" / (job.frame + ".png"), "png"});
      }
      return out;
    };
  };
  BatchOptions o = Options(dir, 1);
  o.run_key = "model 1 overlays";
  ASSERT_TRUE(RunBatch(jobs, per_frame(true, ""), o).ok());
  const fs::path overlay0 = dir / "sequences/00/overlays/000000.png";
  ASSERT_TRUE(fs::exists(overlay0));
  for (const auto& job : jobs) {
    EXPECT_TRUE(IsFrameDone(dir, job, o.run_key));
    EXPECT_FALSE(IsFrameDone(dir, job, "model 2"));
    EXPECT_FALSE(IsFrameDone(dir, job));
    const auto marker = ReadDoneMarker(dir, job);
    ASSERT_TRUE(marker.has_value());
    EXPECT_EQ(marker->run_key, o.run_key);
    EXPECT_EQ(marker->files.size(), 2u);
  }
  o.resume = true;
  auto same = RunBatch(jobs, per_frame(true, ""), o);
  ASSERT_TRUE(same.ok());
  EXPECT_EQ(same->skipped, 4u);
  EXPECT_EQ(same->replaced, 0u);

  // Another key, without overlays, frame 2 failing: every frame is replaced, no overlay stays,
  // and the failed frame keeps nothing of the first run.
  o.run_key = "model 2";
  auto other = RunBatch(jobs, per_frame(false, "000002"), o);
  ASSERT_TRUE(other.ok()) << other.status().ToString();
  EXPECT_EQ(other->skipped, 0u);
  EXPECT_EQ(other->replaced, 4u);
  EXPECT_EQ(other->processed, 3u);
  EXPECT_EQ(other->failed, 1u);
  EXPECT_TRUE(fs::is_empty(dir / "sequences/00/overlays"));
  EXPECT_FALSE(fs::exists(dir / "sequences/00/labels/000002.label"));
  EXPECT_FALSE(fs::exists(DoneMarkerPath(dir, jobs[2])));
  EXPECT_EQ(*io::ReadFile(dir / "sequences/00/labels/000001.label"), FakeBytes(jobs[1]) + "b");
  EXPECT_TRUE(IsFrameDone(dir, jobs[1], "model 2"));

  // A version-1 marker (before run keys) carries the empty key.
  ASSERT_TRUE(io::WriteFileAtomic(DoneMarkerPath(dir, jobs[0]),
                                  "ul_done 1\n" + std::to_string(FakeBytes(jobs[0]).size() + 1) +
                                      " sequences/00/labels/000000.label\n")
                  .ok());
  EXPECT_TRUE(IsFrameDone(dir, jobs[0]));
  EXPECT_FALSE(IsFrameDone(dir, jobs[0], "model 2"));
  EXPECT_EQ(ReadDoneMarker(dir, jobs[0])->run_key, "");
  // A marker whose key line is missing does not parse.
  ASSERT_TRUE(io::WriteFileAtomic(DoneMarkerPath(dir, jobs[3]), "ul_done 2\n12 x.label\n").ok());
  EXPECT_FALSE(ReadDoneMarker(dir, jobs[3]).has_value());

  o.run_key = "two\nlines";
  EXPECT_EQ(RunBatch(jobs, per_frame(false, ""), o).status().code(), ErrorCode::kInvalidArgument);
  fs::remove_all(dir);
}

// One run at a time per OUT: while another holds it (here a lock taken in this process, which
// flock treats as another holder), RunBatch refuses with the holder's pid and writes nothing;
// once released, the run goes ahead, writing its run files before the frames.
TEST(BatchRunnerTest, AnotherRunHoldingOutIsRefused) {
  const fs::path dir = testing::MakeTempDir("runner_lock");
  const auto jobs = MakeJobs(1, 3);
  BatchOptions o = Options(dir, 1);
  o.run_files.push_back({"sequences/00/run.json", "{}\n"});
  const auto per_frame = [](const FrameJob& job) -> Result<FrameOutputs> {
    FrameOutputs out;
    out.files.push_back({fs::path("sequences") / job.sequence / "labels" / (job.frame + ".label"), FakeBytes(job)});
    return out;
  };
  {
    auto held = OutDirLock::Acquire(dir);
    ASSERT_TRUE(held.ok()) << held.status().ToString();
    auto refused = RunBatch(jobs, per_frame, o);
    ASSERT_FALSE(refused.ok());
    EXPECT_EQ(refused.status().code(), ErrorCode::kIoError);
    EXPECT_NE(refused.status().message().find("is being written by another run (pid " + std::to_string(::getpid()) + ")"),
              std::string::npos)
        << refused.status().message();
    EXPECT_FALSE(fs::exists(dir / "sequences"));
  }
  auto ran = RunBatch(jobs, per_frame, o);
  ASSERT_TRUE(ran.ok()) << ran.status().ToString();
  EXPECT_EQ(ran->processed, 3u);
  EXPECT_EQ(*io::ReadFile(dir / "sequences/00/run.json"), "{}\n");
  EXPECT_TRUE(OutDirLock::Acquire(dir).ok());  // released when the run ended
  fs::remove_all(dir);
}

}  // namespace
}  // namespace ul::pipeline
