// Conv variants and the tuner that picks among them (ops::ConvVariant, model/conv_tuning.h): every variant
// gives bitwise the conv of the default one (and the CPU's within the conv tolerance) from empty to large;
// tuning files round-trip and refuse to apply to another device; the tuner's choice runs and changes no bit
// of the flow; the profile names the variant each conv ran; `flow4d tune` replaces no file of the user's.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <span>

#include "flow4d/error.h"
#include "cpu/network.h"
#include "cpu/network_work.h"
#include "host_ref/kernel_map.h"
#include "model/conv_tuning.h"
#include "model/vulkan_network.h"
#include "model/weights.h"
#include "ops/sparse_conv.h"
#include "sparse/site_set.h"
#include "synth/lidar_scene.h"
#include "tests/bitwise.h"
#include "tests/gpu_test.h"
#include "tests/scratch_dir.h"
#include "tests/sparse_util.h"

namespace flow4d {
namespace {

using core::RowMatrix;
constexpr double kTolerance = 1e-5;  // as the other conv tests

class ConvVariantTest : public test::GpuTest {
 protected:
  RowMatrix run(const std::vector<ops::ConvTerm>& terms, uint32_t n_out, uint32_t cout, vk::Buffer* bias,
                const ops::ConvVariant& v) {
    vk::Buffer y(ctx(), std::max<uint64_t>(4, uint64_t(n_out) * cout * 4));
    vk::Sequence seq(ctx());
    ops::sparse_conv(seq, terms, n_out, cout, {bias, core::Activation::LeakyReLU, 0.1f}, y, v);
    seq.run();
    return test::download_rows(y, n_out, cout);
  }
  // Each variant against the default (bitwise) and the default against the CPU.
  void expect_variants_agree(const std::vector<ops::ConvTerm>& terms, const std::vector<ref::ConvTerm>& cpu,
                             uint32_t n_out, uint32_t cout, const std::string& what,
                             std::span<const ops::ConvVariant> variants) {
    const std::vector<float> bias(cout, 0.25f);
    auto b = std::make_unique<vk::Buffer>(ctx(), cout * 4);
    b->upload(bias.data(), cout * 4);
    const RowMatrix standard = run(terms, n_out, cout, b.get(), {});
    const RowMatrix want = ref::sparse_conv(cpu, {bias.data(), core::Activation::LeakyReLU, 0.1f});
    EXPECT_LE(test::relative_error(standard, want), kTolerance) << what;
    for (const ops::ConvVariant& v : variants)
      EXPECT_TRUE(test::bitwise_equal(run(terms, n_out, cout, b.get(), v), standard)) << what << ", " << v.name();
  }
};

// One of each layout, channel width and row order: every pipeline compiles for minutes' worth of a test on
// lavapipe, so the other shapes check these and the first shape checks all variants.
std::vector<ops::ConvVariant> representative_variants() {
  std::vector<ops::ConvVariant> v;
  for (const char* name : {"r16w32o", "r8w128n", "r32w64o", "r8c16w64o", "r8c32w64o", "r16c32w32o", "r32c16w128o"})
    v.push_back(ops::conv_variant_from_name(name));
  return v;
}

TEST_F(ConvVariantTest, EveryVariantGivesTheDefaultsBitsFromEmptyToLarge) {
  for (size_t n : {size_t(0), size_t(3000)}) {
    const core::Grid g{128, 128, 16, 5};
    const core::SiteSet cpu_sites = core::site_set_from_coords(test::surface_coords(g, n, 5), g);
    sparse::SiteSet sites(g, uint32_t(cpu_sites.size()), test::upload_vector(ctx(), cpu_sites.keys));
    vk::Sequence seq(ctx());
    const ops::DeviceKernelMap& spatial = sites.submanifold(seq, {{3, 3, 3, 1}});   // with row orders
    const ops::DeviceKernelMap& temporal = sites.submanifold(seq, {{1, 1, 1, 3}});  // natural only
    seq.run();
    const core::KernelMap cs = ref::submanifold_map(cpu_sites, {{3, 3, 3, 1}}),
                          ct = ref::submanifold_map(cpu_sites, {{1, 1, 1, 3}});
    const uint32_t rows = uint32_t(cpu_sites.size());
    const std::string at = " at " + std::to_string(rows) + " sites";
    const RowMatrix x16 = test::random_rows(rows, 16, 1), x64 = test::random_rows(rows, 64, 2);
    const auto w27 = test::random_weights(27, 16, 16, 3), w3 = test::random_weights(3, 64, 64, 4);
    const auto wa = test::random_weights(1, 16, 32, 5), wb = test::random_weights(1, 64, 32, 6);
    auto bx16 = test::upload_rows(ctx(), x16), bx64 = test::upload_rows(ctx(), x64);
    auto bw27 = test::upload_rows(ctx(), w27.w), bw3 = test::upload_rows(ctx(), w3.w);
    auto bwa = test::upload_rows(ctx(), wa.w), bwb = test::upload_rows(ctx(), wb.w);
    const std::vector<ops::ConvVariant> some = representative_variants();
    expect_variants_agree({{bx16.get(), 16, &spatial, bw27.get()}}, {{&x16, &cs, &w27}}, rows, 16,
                          "(3,3,3,1) 16 -> 16" + at, ops::conv_variants());
    expect_variants_agree({{bx64.get(), 64, &temporal, bw3.get()}}, {{&x64, &ct, &w3}}, rows, 64,
                          "(1,1,1,3) 64 -> 64" + at, some);
    expect_variants_agree({{bx16.get(), 16, nullptr, bwa.get()}, {bx64.get(), 64, nullptr, bwb.get()}},
                          {{&x16, nullptr, &wa}, {&x64, nullptr, &wb}}, rows, 32, "1x1 of [16, 64] -> 32" + at, some);
    // 6 input channels (not a multiple of 4: loaded one at a time) to 24 outputs (not a multiple of 16 or
    // 32: the row-lanes variants fall back to 8 channels per invocation).
    const RowMatrix x6 = test::random_rows(rows, 6, 7);
    const auto w6 = test::random_weights(27, 6, 24, 8);
    auto bx6 = test::upload_rows(ctx(), x6);
    auto bw6 = test::upload_rows(ctx(), w6.w);
    expect_variants_agree({{bx6.get(), 6, &spatial, bw6.get()}}, {{&x6, &cs, &w6}}, rows, 24, "(3,3,3,1) 6 -> 24" + at,
                          some);
  }
}

TEST(ConvVariantNames, RoundTripAndRefuseUnknown) {
  for (const ops::ConvVariant& v : ops::conv_variants()) EXPECT_EQ(ops::conv_variant_from_name(v.name()), v);
  EXPECT_EQ(ops::conv_variants().front(), ops::ConvVariant{});
  EXPECT_EQ(ops::conv_variant_from_name("r8c32w64o"), (ops::ConvVariant{8, 64, true, 32}));
  EXPECT_THROW(ops::conv_variant_from_name("r12w32o"), Error);
  EXPECT_THROW(ops::conv_variant_from_name("r32c32w64o"), Error) << "1024 accumulators per invocation are not offered";
}

// Rows that skip an offset together: a row-lanes subgroup holds `subgroup` invocations of different rows;
// a classic one holds subgroup / (8-channel blocks along x) of them.
TEST(ConvVariantNames, SkipTilesFollowTheLayout) {
  EXPECT_EQ(ops::conv_skip_rows(ops::conv_variant_from_name("r8c32w64o"), 64, 8), 64u);
  EXPECT_EQ(ops::conv_skip_rows(ops::ConvVariant{}, 64, 8), 16u);  // 8 blocks along x fill the subgroup
  EXPECT_EQ(ops::conv_skip_rows(ops::ConvVariant{}, 16, 8), 64u);  // 2 blocks: 4 row groups per subgroup
  EXPECT_EQ(ops::conv_skip_rows(ops::ConvVariant{}, 64, 32), 64u);
  EXPECT_EQ(ops::conv_skip_rows(ops::ConvVariant{}, 64, 0), 16u);  // no subgroup size known: one invocation
}

class DefaultVariantTest : public test::GpuTest {};

// The device's default is one of the variants (the tuner times it against the others), and it is what a
// shape without a tuned choice runs.
TEST_F(DefaultVariantTest, IsOfferedAndIsTheFallback) {
  const ops::ConvVariant d = ops::default_conv_variant(ctx());
  EXPECT_NE(std::find(ops::conv_variants().begin(), ops::conv_variants().end(), d), ops::conv_variants().end())
      << d.name();
  if (ctx().runtime().conv_variant.empty()) {
    if (ctx().info().type == "CPU")
      EXPECT_EQ(d.name(), "r8c32w64o");
    else
      EXPECT_EQ(d, ops::ConvVariant{});
  }
  const model::ConvTuning untuned = model::load_default_tuning(ctx());
  EXPECT_EQ(untuned.fallback(), d);
  model::ConvTuning t(d);
  t.choose({27, 64, 64, 17}, d);
  t.choose({3, 64, 64, 17}, ops::conv_variant_from_name("r8w128o"));
  EXPECT_EQ(t.non_default(), d == ops::conv_variant_from_name("r8w128o") ? 0u : 1u);
  EXPECT_EQ(t.variant({1, 64, 64, 17}), d);

  // FLOW4D_CONV_VARIANT replaces the default; a name that is no variant is refused with the variable's name.
  {
    test::RuntimeSwitch named(ctx(), [](core::RuntimeOptions& o) { o.conv_variant = "r16c16w128o"; });
    EXPECT_EQ(ops::default_conv_variant(ctx()).name(), "r16c16w128o");
  }
  test::RuntimeSwitch unknown(ctx(), [](core::RuntimeOptions& o) { o.conv_variant = "r12w32o"; });
  try {
    ops::default_conv_variant(ctx());
    ADD_FAILURE() << "an unknown variant was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("FLOW4D_CONV_VARIANT"), std::string::npos) << e.what();
  }
}

TEST(ConvTuningFile, RoundTripsAndRefusesAnotherDevice) {
  test::ScratchDir dir("conv_tuning");
  model::ConvTuning t;
  const model::ConvShape a{27, 64, 64, 17}, b{3, 128, 128, 9};
  t.choose(a, ops::conv_variant_from_name("r8w128o"));
  t.choose(b, ops::conv_variant_from_name("r32w64n"));
  const std::string path = dir / "sub/t.json";
  t.save(path, "device A");
  EXPECT_TRUE(model::ConvTuning::is_tuning_file(path));
  const model::ConvTuning back = model::ConvTuning::load(path, "device A");
  EXPECT_EQ(back.variant(a).name(), "r8w128o");
  EXPECT_EQ(back.variant(b).name(), "r32w64n");
  EXPECT_EQ(back.variant({27, 64, 64, 16}), ops::ConvVariant{}) << "an unmeasured shape runs the default";
  const ops::ConvVariant wide = ops::conv_variant_from_name("r16c16w32o");
  EXPECT_EQ(model::ConvTuning::load(path, "device A", wide).variant({27, 64, 64, 16}), wide)
      << "... the device's default";
  try {
    model::ConvTuning::load(path, "device B");
    ADD_FAILURE() << "a file of another device was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("device A"), std::string::npos) << e.what();
  }
  for (const std::string text :
       {"not json", "{\"format\": \"something else\"}",
        "{\"format\": \"flow4d-conv-tuning-1\", \"device\": \"device A\", \"choices\": {\"K1\": \"r9\"}}"}) {
    std::ofstream(dir / "bad.json") << text;
    EXPECT_THROW(model::ConvTuning::load(dir / "bad.json", "device A"), Error) << text;
  }
  EXPECT_FALSE(model::ConvTuning::is_tuning_file(dir / "missing.json"));
  std::ofstream(dir / "bad.json") << "not json";
  EXPECT_FALSE(model::ConvTuning::is_tuning_file(dir / "bad.json"));
}

// A 2-frame model on a 12.8 m box of a tiny scene: every level keeps sites, and a run takes well under a
// second on lavapipe, so all variants can be timed in a test.
model::ModelInput small_input(const model::ModelConfig& cfg) {
  synth::SceneOptions o = synth::SceneOptions::tiny();
  o.frames = 2;
  const auto frames = synth::make_scene(o);
  const std::vector<model::LogFrame> window = io::model_frames(std::span(frames).first(2));
  return model::prepare_input(window, cfg);
}

class ConvTuningTest : public test::GpuTest {};

TEST_F(ConvTuningTest, TheTunersChoiceRunsAndChangesNoBit) {
  model::ModelConfig cfg;
  cfg.voxels.frames = 2;
  cfg.voxels.min = {-6.4f, -6.4f, -3.2f};
  cfg.voxels.max = {6.4f, 6.4f, 3.2f};
  const model::ModelGraph g = model::untrained_graph(cfg, 4);
  const model::ModelInput in = small_input(cfg);
  // Two variants (every one was checked conv by conv above): a whole-network run per variant compiles its
  // pipelines for every conv shape, which on lavapipe is most of a test's time.
  const std::vector<ops::ConvVariant> variants = {ops::default_conv_variant(ctx()),
                                                  ops::conv_variant_from_name("r8w128n")};
  int reported = 0;
  const model::TuneResult r = model::tune_convs(
      ctx(), g, in, 1,
      [&](const ops::ConvVariant&, double ms) {
        EXPECT_GT(ms, 0.0);
        ++reported;
      },
      variants);
  EXPECT_EQ(reported, 2);
  for (const auto& [shape, v] : r.per_shape.choices())
    EXPECT_NE(std::find(variants.begin(), variants.end(), v), variants.end());
  for (double ms : {r.default_ms, r.per_shape_ms, r.uniform_ms}) EXPECT_TRUE(std::isfinite(ms) && ms > 0) << ms;
  EXPECT_TRUE(r.chosen == "default" || r.chosen == "per shape" || r.chosen == "uniform") << r.chosen;
  EXPECT_EQ(r.chosen == "default", r.tuning.size() == 0);

  model::VulkanNetwork standard(ctx(), g);
  const model::ModelOutput want = standard.run(in);
  ASSERT_EQ(standard.step_shapes().size(), g.steps.size());
  for (const std::string& shape : standard.step_shapes()) EXPECT_EQ(r.per_shape.choices().count(shape), 1u) << shape;
  model::Profile profile;
  model::VulkanNetwork tuned(ctx(), g);
  tuned.set_tuning(&r.per_shape);
  tuned.set_profile(&profile);
  const model::ModelOutput got = tuned.run(in);
  EXPECT_TRUE(test::bitwise_equal(got.residual, want.residual));
  ASSERT_EQ(profile.conv_variants.size(), g.steps.size());

  // The issued work --profile reports follows the walk each conv ran (its variant's skip tile, its order):
  // a forced 8-row natural run on a subgroup-less count issues the 8-row natural walks' count.
  const uint32_t lanes = ctx().info().subgroup_size;
  const auto walks_of = [&](const model::VulkanNetwork& n, uint32_t subgroup) {
    std::vector<cpu::ConvWalk> w;
    for (size_t i = 0; i < g.steps.size(); ++i)
      w.push_back({ops::conv_skip_rows(n.step_variants()[i], g.steps[i].cout, subgroup), n.step_variants()[i].ordered});
    return w;
  };
  const cpu::NetworkWork by_default = cpu::network_work(g, in, walks_of(standard, lanes));
  model::VulkanNetwork narrow(ctx(), g);
  narrow.force_variant(ops::conv_variant_from_name("r8w128n"));  // timed above: no new pipelines
  EXPECT_TRUE(test::bitwise_equal(narrow.run(in).residual, want.residual));
  const cpu::NetworkWork by_narrow = cpu::network_work(g, in, walks_of(narrow, 1));
  EXPECT_EQ(by_narrow.real_flops, by_default.real_flops);
  EXPECT_EQ(by_narrow.issued_flops, cpu::network_work(g, in, cpu::uniform_walks(g, {8, false})).issued_flops);
  EXPECT_NE(by_narrow.issued_flops, by_default.issued_flops);
  EXPECT_GE(by_default.issued_flops, by_default.real_flops);
  // Per layer (the profile's slowest-layers table): one entry per step, summing to the totals; each step
  // issues at least its real work, and an identity-map (1x1) step exactly that.
  ASSERT_EQ(by_default.step_real_flops.size(), g.steps.size());
  ASSERT_EQ(by_default.step_issued_flops.size(), g.steps.size());
  uint64_t real = 0, issued = 0;
  for (size_t i = 0; i < g.steps.size(); ++i) {
    real += by_default.step_real_flops[i];
    issued += by_default.step_issued_flops[i];
    EXPECT_GT(by_default.step_real_flops[i], 0u) << g.steps[i].name;
    EXPECT_GE(by_default.step_issued_flops[i], by_default.step_real_flops[i]) << g.steps[i].name;
    if (g.steps[i].map == model::ConvStep::Map::Identity) {
      EXPECT_EQ(by_default.step_issued_flops[i], by_default.step_real_flops[i]) << g.steps[i].name;
    }
  }
  EXPECT_EQ(real, by_default.real_flops);
  EXPECT_EQ(issued, by_default.issued_flops);
  EXPECT_TRUE(cpu::network_work(g, in).step_issued_flops.empty()) << "no walks, no issued work";
  for (size_t i = 0; i < g.steps.size(); ++i) {
    const std::string& ran = profile.conv_variants.at(g.steps[i].name);
    EXPECT_EQ(ran, r.per_shape.choices().at(standard.step_shapes()[i]).name() + " (" + standard.step_shapes()[i] + ")");
  }
}

TEST_F(ConvTuningTest, TuneReplacesNoFileOfTheUsers) {
  test::ScratchDir dir("tune_cli");
  const std::string mine = dir / "notes.json";
  std::ofstream(mine) << "{\"my\": \"data\"}\n";
  const std::string cmd =
      std::string(FLOW4D_CLI_PATH) + " tune --scale tiny --frames 2 --out " + mine + " > /dev/null 2>&1";
  const int status = std::system(cmd.c_str());
  EXPECT_NE(status, 0);
  std::ifstream in(mine);
  const std::string kept((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(kept, "{\"my\": \"data\"}\n");
}

// --variants times the default and the named variants only (a short search on a slow device), and an
// unknown name is refused, naming the variants there are, before a tuning file is written.
TEST_F(ConvTuningTest, TuneTimesOnlyTheNamedVariants) {
  test::ScratchDir dir("tune_variants");
  const std::string out = dir / "tuning.json", log = dir / "tune.log";
  const std::string cli = std::string(FLOW4D_CLI_PATH) + " tune --scale tiny --frames 2 --repeats 1 --out " + out;
  EXPECT_NE(std::system((cli + " --variants r16w32o,r99 > " + log + " 2>&1").c_str()), 0);
  EXPECT_FALSE(std::filesystem::exists(out));
  std::ifstream refused(log);
  const std::string message((std::istreambuf_iterator<char>(refused)), std::istreambuf_iterator<char>());
  EXPECT_NE(message.find("'r99' is not a conv variant"), std::string::npos) << message;
  EXPECT_NE(message.find("r8c32w64o"), std::string::npos) << "the known names are listed: " << message;

  const ops::ConvVariant fallback = ops::default_conv_variant(ctx());
  const std::string other = fallback.name() == "r16w32o" ? "r8w32o" : "r16w32o";
  ASSERT_EQ(std::system((cli + " --variants " + other + "," + other + " > " + log + " 2>&1").c_str()), 0);
  std::ifstream ran(log);
  const std::string text((std::istreambuf_iterator<char>(ran)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("tune: 2 conv variants"), std::string::npos) << text;
  EXPECT_NE(text.find("  " + fallback.name() + " "), std::string::npos) << "the default is timed though not named";
  EXPECT_NE(text.find("  " + other + " "), std::string::npos) << text;
  EXPECT_TRUE(model::ConvTuning::is_tuning_file(out));
}

}  // namespace
}  // namespace flow4d
