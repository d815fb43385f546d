// Engines under stress (issue 43): one Engine shared by several threads, logs whose frames lost their
// ground masks, and allocation failures inside OpenMP regions. Each case once crashed or gave silent
// garbage: lavapipe segfaulted under two threads' predicts, a frame without ground_mask moved the flow by
// up to 2.5 m with no word, and a std::bad_alloc inside map_pairs' parallel region aborted the process.
#include <gtest/gtest.h>
#include <hdf5.h>
#include <malloc.h>
#include <sys/resource.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <new>
#include <thread>

#include "core/parallel.h"
#include "cpu/map_pairs.h"
#include "flow4d/engine.h"
#include "flow4d/error.h"
#include "flow4d/log.h"
#include "flow4d/opensceneflow.h"
#include "synth/lidar_scene.h"
#include "tests/error_of.h"
#include "tests/gpu_test.h"
#include "tests/scratch_dir.h"
#include "train/sample.h"

// AddressSanitizer reserves terabytes of shadow memory up front, so RLIMIT_AS cannot bound what a test
// allocates under it.
#if defined(__SANITIZE_ADDRESS__)
#define FLOW4D_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define FLOW4D_ASAN 1
#endif
#endif

namespace flow4d {
namespace {

using test::error_of;

std::vector<io::FrameData> tiny_scene(int frames, uint32_t seed) {
  synth::SceneOptions o = synth::SceneOptions::tiny();
  o.frames = frames;
  o.seed = seed;
  return synth::make_scene(o);
}

std::vector<Frame> as_frames(const std::vector<io::FrameData>& scene) {
  std::vector<Frame> out;
  for (const auto& f : scene) out.push_back({f.timestamp, f.lidar, f.pose, f.ground_mask});
  return out;
}

std::vector<FrameView> views(const std::vector<Frame>& frames) {
  std::vector<FrameView> v;
  for (const Frame& f : frames) v.push_back(f.view());
  return v;
}

bool same_bits(const Prediction& a, const Prediction& b) {
  return a.flow.size() == b.flow.size() && a.is_dynamic == b.is_dynamic && a.sites == b.sites &&
         std::memcmp(a.flow.data(), b.flow.data(), a.flow.size() * sizeof(float)) == 0;
}

// `threads` threads each predict `window` `each` times on the one `engine`, while another asks for its
// profile and device: every prediction must be bitwise the single-threaded one.
void expect_shared_engine_matches_one_thread(Engine& engine, const std::vector<FrameView>& window, int threads,
                                             int each) {
  const Prediction want = engine.predict(window);
  std::vector<std::vector<Prediction>> got(static_cast<size_t>(threads));
  std::vector<std::string> errors(static_cast<size_t>(threads) + 1);
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t)
    pool.emplace_back([&, t] {
      try {
        for (int i = 0; i < each; ++i) got[size_t(t)].push_back(engine.predict(window));
      } catch (const std::exception& e) {
        errors[size_t(t)] = e.what();
      }
    });
  pool.emplace_back([&] {
    try {
      for (int i = 0; i < 4 * each; ++i) {
        (void)engine.profile_table();
        (void)engine.device_name();
        (void)engine.validation_errors();
        engine.add_io_time("read input", 0.1);
      }
    } catch (const std::exception& e) {
      errors.back() = e.what();
    }
  });
  for (std::thread& t : pool) t.join();
  for (size_t t = 0; t < errors.size(); ++t) EXPECT_EQ(errors[t], "") << "thread " << t;
  const std::string samples = "profile: " + std::to_string(1 + threads * each) + " sample(s)";
  EXPECT_NE(engine.profile_table().find(samples), std::string::npos) << "every run counted once";
  for (int t = 0; t < threads; ++t) {
    ASSERT_EQ(got[size_t(t)].size(), size_t(each)) << "thread " << t;
    for (int i = 0; i < each; ++i) EXPECT_TRUE(same_bits(got[size_t(t)][size_t(i)], want)) << t << "/" << i;
  }
}

TEST(EngineSafetyTest, ThreadsSharingACpuEngineGetTheSingleThreadedFlow) {
  const std::vector<Frame> frames = as_frames(tiny_scene(2, 21));
  Engine engine(Model::untrained(2, 3), {.backend = Backend::Cpu, .profile = true});
  expect_shared_engine_matches_one_thread(engine, views(frames), 3, 2);
}

TEST(EngineSafetyTest, ThreadsSharingAVulkanEngineGetTheSingleThreadedFlow) {
  FLOW4D_REQUIRE_VULKAN();
  const std::vector<Frame> frames = as_frames(tiny_scene(2, 22));
  Engine engine(Model::untrained(2, 3), {.backend = Backend::Vulkan, .profile = true});
  expect_shared_engine_matches_one_thread(engine, views(frames), 2, 2);
  EXPECT_EQ(engine.validation_errors(), 0u);
}

// A copy of `log` at `out` without the ground_mask of the frames `drop` (indices; all frames when empty).
std::string without_masks(const std::string& log, const std::string& out, std::vector<size_t> drop) {
  std::filesystem::copy_file(log, out, std::filesystem::copy_options::overwrite_existing);
  std::vector<std::string> frames;
  {
    const OpenSceneFlowLog read(out);  // closed before HDF5 opens the file for writing
    for (size_t i = 0; i < read.size(); ++i) frames.push_back(read.timestamp(i));
  }
  if (drop.empty())
    for (size_t i = 0; i < frames.size(); ++i) drop.push_back(i);
  const hid_t file = H5Fopen(out.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  EXPECT_GE(file, 0);
  for (size_t i : drop) EXPECT_GE(H5Ldelete(file, (frames[i] + "/ground_mask").c_str(), H5P_DEFAULT), 0) << i;
  H5Fclose(file);
  return out;
}

LogSummary predict_whole(const std::string& log, GroundMode ground, MemorySink& sink) {
  Engine engine(Model::untrained(2, 3), {.backend = Backend::Cpu, .ground = ground});
  OpenSceneFlowLog source(log);
  return predict_log(engine, source, sink);
}

// Under --ground file (GroundMode::Given, the default) a log frame without ground_mask is refused, naming
// the log, the frame and the way out; auto and none still run such logs, and none gives the intact log's
// flow (it reads no mask either way).
TEST(EngineSafetyTest, AGivenGroundModeRefusesALogFrameWithoutAMask) {
  test::ScratchDir dir("ground_missing");
  const std::string intact = dir / "intact.h5";
  synth::write_log(intact, tiny_scene(3, 23), true);
  const std::string one = without_masks(intact, dir / "one.h5", {1}), none = without_masks(intact, dir / "none.h5", {});
  const std::string frame1 = OpenSceneFlowLog(intact).timestamp(1), frame0 = OpenSceneFlowLog(intact).timestamp(0);
  for (const auto& [log_name, frame] : {std::pair{one, frame1}, std::pair{none, frame0}}) {
    const std::string& log = log_name;  // a lambda may not capture a structured binding (clang before 16)
    MemorySink sink;
    const std::string e = error_of([&] { predict_whole(log, GroundMode::Given, sink); });
    EXPECT_NE(e.find("'" + log + "' frame " + frame + " has no ground mask"), std::string::npos) << e;
    EXPECT_NE(e.find("pass --ground auto to segment it, or --ground none"), std::string::npos) << e;
    EXPECT_NE(e.find("ground='auto'"), std::string::npos) << e;
    EXPECT_FALSE(sink.committed);
  }
  MemorySink want, got, automatic;
  predict_whole(intact, GroundMode::None, want);
  EXPECT_EQ(predict_whole(one, GroundMode::None, got).frames, 2u);
  for (size_t i = 0; i < want.predictions.size(); ++i)
    EXPECT_TRUE(same_bits(got.predictions[i], want.predictions[i])) << i;
  EXPECT_EQ(predict_whole(none, GroundMode::Auto, automatic).frames, 2u);
  EXPECT_FALSE(automatic.predictions[0].ground.empty());
}

// Engine::predict on a log's frames: a window where one frame lost its mask is refused, whichever frame
// it is; without any mask the window has no ground points (arrays of one's own need none).
TEST(EngineSafetyTest, AWindowWithMasksOnOnlySomeFramesIsRefused) {
  const std::vector<Frame> frames = as_frames(tiny_scene(2, 24));
  Engine engine(Model::untrained(2, 3), {.backend = Backend::Cpu});
  for (size_t lost : {size_t(0), size_t(1)}) {
    std::vector<Frame> w = frames;
    w[lost].ground.clear();
    const std::string e = error_of([&] { engine.predict(views(w)); });
    EXPECT_NE(e.find("frame " + std::to_string(lost) + " (" + w[lost].timestamp + ") has no ground mask"),
              std::string::npos)
        << e;
    EXPECT_NE(e.find("ground='auto'"), std::string::npos) << e;
    Engine automatic(Model::untrained(2, 3), {.backend = Backend::Cpu, .ground = GroundMode::Auto});
    EXPECT_EQ(automatic.predict(views(w)).size(), w[0].size());
  }
  std::vector<Frame> bare = frames;
  for (Frame& f : bare) f.ground.clear();
  EXPECT_EQ(engine.predict(views(bare)).size(), frames[0].size());
}

// Training takes each frame's ground mask, as infer's default does: a log with a frame without one is
// refused before any step, naming it.
TEST(EngineSafetyTest, TrainingRefusesALogFrameWithoutAMask) {
  test::ScratchDir dir("ground_missing_train");
  const std::string intact = dir / "intact.h5";
  synth::write_log(intact, tiny_scene(3, 25), true);
  const std::string one = without_masks(intact, dir / "one.h5", {2});
  EXPECT_EQ(train::load_log(intact).frames.size(), 3u);
  const std::string e = error_of([&] { train::load_log(one); });
  EXPECT_NE(e.find("'" + one + "' frame " + OpenSceneFlowLog(intact).timestamp(2) + " has no ground_mask"),
            std::string::npos)
      << e;
}

// What a body throws inside a parallel loop reaches the caller after the loop (the first one), and the
// loop's other iterations still ran or were skipped, never aborting the process.
TEST(EngineSafetyTest, AnExceptionInAParallelLoopReachesTheCaller) {
  core::ParallelErrors errors;
  std::atomic<int> ran{0};
#pragma omp parallel for schedule(dynamic)
  for (int i = 0; i < 64; ++i)
    errors.run([&] {
      ++ran;
      if (i == 5) throw Error("iteration 5");
    });
  EXPECT_TRUE(errors.failed());
  EXPECT_EQ(error_of([&] { errors.rethrow(); }), "iteration 5");
  EXPECT_GE(ran.load(), 1);
  EXPECT_EQ(error_of([&] {
              ref::for_each_row_block(5000, [](Eigen::Index first, Eigen::Index) {
                if (first == 2048) throw Error("block at 2048");
              });
            }),
            "block at 2048");
}

// A kernel map whose pairs need more memory than the child may have: map_pairs' allocations fail inside
// its parallel region, and the std::bad_alloc must reach this caller. Run in a fresh process (the
// threadsafe death-test style re-executes the binary: libgomp's threads do not survive a fork).
[[noreturn]] void map_pairs_under_a_memory_limit() {
  core::KernelMap m{1u << 18, 27, {}};
  m.table.resize(size_t(m.n_out) * m.K);
  for (size_t e = 0; e < m.table.size(); ++e) m.table[e] = int32_t(e / m.K);  // every entry a pair: 56 MB of them
  // Each block's lists (110 KB) mapped on their own, so each counts against the limit: inside the address
  // space an arena has already reserved they would not.
  mallopt(M_MMAP_THRESHOLD, 64 << 10);
  {
    const cpu::MapPairs warm = cpu::map_pairs(core::KernelMap{4096, 27, std::vector<int32_t>(4096 * 27, 0)});
    (void)warm;  // the thread team and its stacks exist before the limit
  }
  long pages = 0, rss = 0;
  if (FILE* f = std::fopen("/proc/self/statm", "r")) {
    if (std::fscanf(f, "%ld %ld", &pages, &rss) != 2) pages = 0;
    std::fclose(f);
  }
  const rlim_t limit = rlim_t(pages) * rlim_t(sysconf(_SC_PAGESIZE)) + (16u << 20);
  const rlimit r{limit, limit};
  if (pages == 0 || setrlimit(RLIMIT_AS, &r) != 0) {
    std::fprintf(stderr, "cannot set the limit\n");
    std::_Exit(2);
  }
  try {
    const cpu::MapPairs p = cpu::map_pairs(m);
    std::fprintf(stderr, "no allocation failed (%zu blocks)\n", p.blocks.size());
    std::_Exit(3);
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "bad_alloc reached the caller\n");
    std::_Exit(0);
  }
}

TEST(EngineSafetyDeathTest, AnAllocationFailureInMapPairsReachesTheCaller) {
#ifdef FLOW4D_ASAN
  GTEST_SKIP() << "under AddressSanitizer RLIMIT_AS cannot bound allocations (it reserves its shadow memory)";
#endif
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_EXIT(map_pairs_under_a_memory_limit(), ::testing::ExitedWithCode(0), "bad_alloc reached the caller");
}

}  // namespace
}  // namespace flow4d
