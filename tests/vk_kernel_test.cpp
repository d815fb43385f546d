// The self-test kernel against its CPU twin, specialization constants, ranged bindings above the device's
// binding limit, timestamps, and the runtime's refusals.
#include <dlfcn.h>
#include <gtest/gtest.h>

#include <chrono>
#include <cstring>
#include <thread>
#include <vector>

#include "flow4d/error.h"
#include "host_ref/axpy.h"
#include "ops/axpy.h"
#include "tests/gpu_test.h"
#include "vk/kernel.h"
#include "vk/sequence.h"
#include "vk/shader_registry.h"

namespace flow4d {
namespace {

void fill_inputs(size_t n, std::vector<float>& x, std::vector<float>& y) {
  x.resize(n);
  y.resize(n);
  for (size_t i = 0; i < n; ++i) {
    x[i] = float(int(i % 2001) - 1000) * 0.37f;
    y[i] = float((i * 2654435761u) % 10007) * 1e-3f;
  }
}

size_t bitwise_mismatches(const std::vector<float>& a, const std::vector<float>& b) {
  size_t m = 0;
  for (size_t i = 0; i < a.size(); ++i) m += std::memcmp(&a[i], &b[i], sizeof(float)) != 0;
  return m + (a.size() != b.size());
}

// fill_inputs' x and y of n values, uploaded.
struct AxpyBuffers {
  std::vector<float> x, y;
  vk::Buffer bx, by;
  AxpyBuffers(vk::Context& ctx, size_t n) : bx(ctx, n * 4), by(ctx, n * 4) {
    fill_inputs(n, x, y);
    bx.upload(x);
    by.upload(y);
  }
};

// Runs ops::axpy on the device and returns y.
std::vector<float> gpu_axpy(vk::Context& ctx, const std::vector<float>& x, const std::vector<float>& y, float a,
                            float bias) {
  vk::Buffer bx(ctx, x.size() * 4), by(ctx, y.size() * 4);
  bx.upload(x);
  by.upload(y);
  vk::Sequence seq(ctx);
  ops::axpy(seq, bx, by, x.size(), a, bias);
  seq.run();
  return by.download_as<float>(y.size());
}

class KernelTest : public test::GpuTest {};

TEST_F(KernelTest, AxpyMatchesHostRefBitwise) {
  for (size_t n : {0, 1, 63, 64, 65, 1000, 1 << 20}) {
    std::vector<float> x, y;
    fill_inputs(n, x, y);
    const auto got = gpu_axpy(ctx(), x, y, -1.25f, 0.5f);
    ref::axpy(-1.25f, x, y, 0.5f);
    EXPECT_EQ(bitwise_mismatches(got, y), 0u) << "n = " << n;
  }
}

TEST_F(KernelTest, SpecializationConstantsTakeEffect) {
  std::vector<float> x, y;
  fill_inputs(257, x, y);
  const auto plain = gpu_axpy(ctx(), x, y, 2.0f, 0.0f);
  const auto biased = gpu_axpy(ctx(), x, y, 2.0f, 3.0f);
  for (size_t i = 0; i < x.size(); ++i) {
    const float ax = 2.0f * x[i];
    const float s = ax + y[i];
    ASSERT_EQ(plain[i], s) << i;
    ASSERT_EQ(biased[i], s + 3.0f) << i;
  }
  // Workgroup size is specialization constant 0: a different value is a different pipeline and still
  // covers every element.
  vk::Kernel& k64 = ctx().kernel(shaders::axpy, {64, vk::spec_float(0)});
  vk::Kernel& k32 = ctx().kernel(shaders::axpy, {32, vk::spec_float(0)});
  EXPECT_NE(&k64, &k32);
  EXPECT_EQ(&k64, &ctx().kernel(shaders::axpy, {64, vk::spec_float(0)})) << "kernels are cached";
  EXPECT_EQ(k64.local_size_x(), 64u);
  EXPECT_EQ(k32.local_size_x(), 32u);
  vk::Buffer bx(ctx(), x.size() * 4), by(ctx(), y.size() * 4);
  bx.upload(x);
  by.upload(y);
  vk::Sequence seq(ctx());
  struct Push {
    uint32_t n;
    float a;
  };
  seq.dispatch_items(k32, {bx, by}, Push{uint32_t(x.size()), 2.0f}, x.size());
  seq.run();
  EXPECT_EQ(bitwise_mismatches(by.download_as<float>(y.size()), plain), 0u);
}

TEST_F(KernelTest, ReflectsBindingsAndLocalSize) {
  const shaders::EmbeddedShader* axpy = nullptr;
  for (const auto& s : shaders::all())
    if (std::string(s.name) == "axpy") axpy = &s;
  ASSERT_NE(axpy, nullptr);
  const vk::ShaderInterface iface = vk::reflect(axpy->words, axpy->word_count, "axpy");
  EXPECT_EQ(iface.bindings, 2u);
  EXPECT_EQ(iface.local_size_spec_id[0], 0);
  EXPECT_EQ(iface.writes, (std::vector<bool>{false, true}));               // x is readonly, y is written
  EXPECT_EQ(iface.push_bytes, 8u);                                         // uint n; float a
  EXPECT_EQ(ctx().kernel(shaders::warp_voxel_keys).push_bytes(), 48u);     // vec4 min_voxel; uvec4 grid; uint x 4
  EXPECT_EQ(ctx().kernel(shaders::vfe_voxel, {16, 8}).push_bytes(), 24u);  // vec4 min_voxel; uint first, n
  EXPECT_EQ(ctx().kernel(shaders::kmap_down_mark).push_bytes(), 4u);       // uint level
  // Uniform blocks are told from storage buffers, and are never written.
  vk::Kernel& head = ctx().kernel(shaders::point_head, {0});
  for (uint32_t b = 0; b < head.binding_count(); ++b) {
    EXPECT_EQ(head.uniform(b), b == 5) << "binding " << b;
    EXPECT_EQ(head.descriptor_type(b), b == 5 ? VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER : VK_DESCRIPTOR_TYPE_STORAGE_BUFFER);
  }
  EXPECT_FALSE(head.writes(5));
  EXPECT_TRUE(head.writes(6));
  vk::Kernel& vfe = ctx().kernel(shaders::vfe_voxel, {16, 8});
  EXPECT_TRUE(vfe.uniform(5) && vfe.uniform(6) && !vfe.uniform(4) && !vfe.uniform(7));
  EXPECT_EQ(ctx().kernel(shaders::axpy, {64, vk::spec_float(0)}).uniform(0), false);
  const uint32_t junk[] = {1, 2, 3, 4, 5, 6};
  EXPECT_THROW(vk::reflect(junk, 6, "junk"), Error);
  // A misspelt shaders::name does not compile; a ShaderId made by hand from an unknown name is refused.
  EXPECT_THROW(ctx().kernel(shaders::ShaderId{"no_such_shader"}), Error);
}

// Above maxStorageBufferRange the op binds the buffer in ranges; every element must still be right, and
// >33 M items also exercises folding workgroups into y.
TEST_F(KernelTest, RangedBindingsAboveTheBindingLimit) {
  const uint64_t limit = ctx().limits().max_storage_buffer_range;
  if (limit > (1ull << 30)) GTEST_SKIP() << "binding limit " << limit << " B: a test buffer above it is too large here";
  const size_t n = (limit + (32ull << 20)) / 4;  // the limit plus 32 MiB
  std::vector<float> x, y;
  fill_inputs(n, x, y);
  const auto got = gpu_axpy(ctx(), x, y, 0.75f, 0.0f);
  ref::axpy(0.75f, x, y, 0.0f);
  EXPECT_EQ(bitwise_mismatches(got, y), 0u);

  vk::Buffer big(ctx(), n * 4), other(ctx(), n * 4);
  vk::Sequence seq(ctx());
  struct Push {
    uint32_t n;
    float a;
  };
  try {
    seq.dispatch_items(ctx().kernel(shaders::axpy, {64, vk::spec_float(0)}), {big, other}, Push{1, 1.0f}, 1);
    ADD_FAILURE() << "binding more than maxStorageBufferRange was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("maxStorageBufferRange"), std::string::npos) << e.what();
  }
}

// A uniform block is held to the uniform limits, not the storage ones: a range past
// maxUniformBufferRange, or an offset off minUniformBufferOffsetAlignment, is refused before recording.
TEST_F(KernelTest, UniformBindingsKeepTheUniformLimits) {
  const vk::DeviceLimits& lim = ctx().limits();
  ASSERT_GE(lim.max_uniform_buffer_range, 16384u);
  ASSERT_GE(lim.uniform_offset_alignment, 4u);
  vk::Kernel& k = ctx().kernel(shaders::vfe_voxel, {16, 8});
  vk::Buffer small(ctx(), 4096), big(ctx(), lim.max_uniform_buffer_range + 4096);
  struct Push {
    float min_voxel[4];
    uint32_t first, n;
  } push{};
  const auto bind = [&](vk::BufferRange weights, const char* want) {
    vk::Sequence seq(ctx());
    try {
      seq.dispatch_items(k, {small, small, small, small, small, weights, small, small}, push, 1);
      ADD_FAILURE() << "accepted: " << want;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(want), std::string::npos) << e.what();
    }
  };
  bind(vk::BufferRange(big), "maxUniformBufferRange");
  if (lim.uniform_offset_alignment > 4) bind(vk::BufferRange(small, 4, 576), "minUniformBufferOffsetAlignment");
}

TEST_F(KernelTest, TimestampsAreMonotonicAndNonZero) {
  if (!ctx().limits().timestamps) GTEST_SKIP() << "device has no timestamp queries";
  AxpyBuffers b(ctx(), 1 << 18);
  const std::vector<float>& x = b.x;
  const std::vector<float>& y = b.y;
  vk::Buffer &bx = b.bx, &by = b.by;
  vk::Sequence seq(ctx());
  for (int i = 0; i < 5; ++i) ops::axpy(seq, bx, by, x.size(), 1.0f);  // a dependent chain
  seq.run();
  const auto& t = seq.timings();
  ASSERT_EQ(t.size(), 5u);
  for (size_t i = 0; i < t.size(); ++i) {
    EXPECT_EQ(t[i].name, "axpy");
    EXPECT_GT(t[i].ns(), 0u) << "dispatch " << i;
    EXPECT_GE(t[i].end_ns, t[i].start_ns);
    if (i) {
      EXPECT_GE(t[i].start_ns, t[i - 1].end_ns) << "dependent dispatches overlap";
    }
  }
  // A Sequence records again after run(); timings accumulate, placed after the earlier ones.
  const uint64_t first_end = t.back().end_ns;
  ops::axpy(seq, bx, by, x.size(), 1.0f);
  seq.run();
  ASSERT_EQ(seq.timings().size(), 6u);
  EXPECT_GE(seq.timings()[5].start_ns, first_end);
  EXPECT_GT(seq.timings()[5].ns(), 0u);
  seq.clear_timings();
  EXPECT_TRUE(seq.timings().empty());
  std::vector<float> expect = y;
  for (int i = 0; i < 6; ++i) ref::axpy(1.0f, x, expect);
  EXPECT_EQ(bitwise_mismatches(by.download_as<float>(y.size()), expect), 0u);
}

// Sequence::recording_ms (what --profile calls "recording") counts the host time from a submission's first
// command to its submit, host work between commands included, and not the wait for the device.
TEST_F(KernelTest, RecordingTimeCountsRecordingNotTheWait) {
  if (!ctx().limits().timestamps) GTEST_SKIP() << "device has no timestamp queries";
  AxpyBuffers b(ctx(), 1 << 20);
  const std::vector<float>& x = b.x;
  vk::Buffer &bx = b.bx, &by = b.by;
  vk::Sequence seq(ctx());
  seq.run();  // nothing recorded
  EXPECT_EQ(seq.recording_ms(), 0.0);
  ops::axpy(seq, bx, by, x.size(), 1.0f);
  std::this_thread::sleep_for(std::chrono::milliseconds(30));
  ops::axpy(seq, bx, by, x.size(), 1.0f);
  seq.run();
  const double first = seq.recording_ms();
  EXPECT_GE(first, 30.0);
  seq.clear_timings();
  for (int i = 0; i < 20; ++i) ops::axpy(seq, bx, by, x.size(), 1.0f);
  seq.run();
  double gpu_ms = 0;
  for (const auto& t : seq.timings()) gpu_ms += t.ns() * 1e-6;
  EXPECT_LT(seq.recording_ms() - first, gpu_ms) << "the wait for " << gpu_ms << " ms of GPU work was counted";
}

// A Sequence run with keep submits the same commands again on replay(), reading what the host wrote at
// its input() places in between (staged or, for a mapped buffer, in place), and refuses to be extended.
TEST_F(KernelTest, AKeptSequenceReplaysOnNewInputs) {
  const size_t n = 3000;
  std::vector<float> x, y, x2(n);
  fill_inputs(n, x, y);
  for (size_t i = 0; i < n; ++i) x2[i] = float(i % 17) - 8.5f;
  for (bool mapped : {false, true}) {
    SCOPED_TRACE(mapped ? "input buffer mapped" : "input staged");
    vk::Buffer bx(ctx(), n * 4, mapped), by(ctx(), n * 4);
    vk::Sequence seq(ctx());
    float* in = static_cast<float*>(seq.input(bx, n * 4));
    ASSERT_NE(in, nullptr);
    EXPECT_EQ(seq.input(bx, 0), nullptr);
    seq.fill(by, 0);
    ops::axpy(seq, bx, by, n, 2.0f, 1.0f);
    std::memcpy(in, x.data(), n * 4);
    seq.run(true);
    EXPECT_TRUE(seq.kept());
    std::vector<float> want(n, 0.0f);
    ref::axpy(2.0f, x, want, 1.0f);
    EXPECT_EQ(bitwise_mismatches(by.download_as<float>(n), want), 0u);
    std::memcpy(in, x2.data(), n * 4);
    seq.replay();
    std::fill(want.begin(), want.end(), 0.0f);
    ref::axpy(2.0f, x2, want, 1.0f);
    EXPECT_EQ(bitwise_mismatches(by.download_as<float>(n), want), 0u) << "the replay did not read the new input";
    EXPECT_EQ(seq.submissions(), 2);
    EXPECT_THROW(ops::axpy(seq, bx, by, n, 1.0f), Error);
    EXPECT_THROW(seq.run(), Error);
  }
  vk::Sequence unkept(ctx());
  EXPECT_THROW(unkept.replay(), Error);
}

// Barriers go only where a command would race with one since the last barrier: reads of a shared input
// overlap; a read of what was written, or a write of what was read or written, waits. Synchronization
// validation (on in every GPU test) would report a barrier left out wrongly.
TEST_F(KernelTest, BarriersOnlyWhereCommandsRace) {
  std::vector<float> x, y1;
  fill_inputs(5000, x, y1);
  std::vector<float> y2(y1.rbegin(), y1.rend());
  vk::Buffer bx(ctx(), x.size() * 4), b1(ctx(), y1.size() * 4), b2(ctx(), y2.size() * 4);
  bx.upload(x);
  b1.upload(y1);
  b2.upload(y2);
  vk::Sequence seq(ctx());
  auto& barriers = ctx().count_work().barriers;
  const uint64_t start = barriers;
  ops::axpy(seq, bx, b1, x.size(), 2.0f);  // both read x only: no barrier between them
  ops::axpy(seq, bx, b2, x.size(), 3.0f);
  EXPECT_EQ(barriers - start, 0u);
  ops::axpy(seq, b1, b2, x.size(), 1.0f);  // reads b1, written above: read after write
  EXPECT_EQ(barriers - start, 1u);
  seq.fill(bx, 0);  // x's readers are behind the barrier already
  EXPECT_EQ(barriers - start, 1u);
  ops::axpy(seq, bx, b1, x.size(), 1.0f);  // reads the fill's x: read after write
  EXPECT_EQ(barriers - start, 2u);
  seq.fill(bx, 0x3f800000u);  // overwrites x, just read: write after read
  EXPECT_EQ(barriers - start, 3u);
  seq.run();
  std::vector<float> e1 = y1, e2 = y2, zeros(x.size(), 0.0f);
  ref::axpy(2.0f, x, e1);
  ref::axpy(3.0f, x, e2);
  ref::axpy(1.0f, e1, e2);
  ref::axpy(1.0f, zeros, e1);
  EXPECT_EQ(bitwise_mismatches(b1.download_as<float>(x.size()), e1), 0u);
  EXPECT_EQ(bitwise_mismatches(b2.download_as<float>(x.size()), e2), 0u);
  EXPECT_EQ(bitwise_mismatches(bx.download_as<float>(x.size()), std::vector<float>(x.size(), 1.0f)), 0u);
}

TEST_F(KernelTest, BadDispatchesAreRefused) {
  vk::Buffer a(ctx(), 1024), b(ctx(), 1024);
  vk::Kernel& k = ctx().kernel(shaders::axpy, {64, vk::spec_float(0)});
  vk::Sequence seq(ctx());
  struct Push {
    uint32_t n;
    float a;
  };
  EXPECT_THROW(seq.dispatch(k, {a}, Push{1, 1}, 1), Error) << "too few bindings";
  EXPECT_THROW(seq.dispatch(k, {a, {b, 4, 16}}, Push{1, 1}, 1), Error) << "misaligned offset";
  EXPECT_THROW(seq.dispatch(k, {a, {b, 1008, 32}}, Push{1, 1}, 1), Error) << "range past the end";
  EXPECT_THROW(seq.dispatch(k, {a, b}, Push{1, 1}, ctx().limits().max_workgroup_count[0] + 1ull), Error);
  EXPECT_THROW(ops::axpy(seq, a, b, 1000, 1.0f), Error) << "n larger than the buffers";
  struct Longer {
    uint32_t n;
    float a;
    uint32_t extra;
  };
  EXPECT_THROW(seq.dispatch(k, {a, b}, Longer{1, 1, 0}, 1), Error) << "a push struct the shader does not declare";
  EXPECT_THROW(seq.dispatch(k, {a, b}, uint32_t(1), 1), Error) << "a push struct shorter than the shader's";
  seq.run();  // nothing was recorded; must be a no-op
  EXPECT_TRUE(seq.timings().empty());
}

// The validation counter must see real errors, or "zero validation errors" in every other test means
// nothing. A deliberately invalid call on a private Context.
TEST(ValidationTest, ErrorsAreCounted) {
  FLOW4D_REQUIRE_VULKAN();
  vk::Context ctx({.validation = true, .runtime = test::runtime()});
  ASSERT_TRUE(ctx.validation_enabled());
  EXPECT_EQ(ctx.validation_errors(), 0u);
  VkBufferCreateInfo info{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
  info.size = 0;  // VUID-VkBufferCreateInfo-size-00912
  info.usage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT;
  VkBuffer buf = VK_NULL_HANDLE;
  std::fprintf(stderr, "[expected] the next validation error is provoked on purpose:\n");
  // volk's function pointers are private to libflow4d, so the test asks the loader for its own.
  void* loader = dlopen("libvulkan.so.1", RTLD_NOW | RTLD_LOCAL);
  ASSERT_NE(loader, nullptr);
  const auto get_proc = reinterpret_cast<PFN_vkGetDeviceProcAddr>(dlsym(loader, "vkGetDeviceProcAddr"));
  ASSERT_NE(get_proc, nullptr);
  const auto create = reinterpret_cast<PFN_vkCreateBuffer>(get_proc(ctx.device(), "vkCreateBuffer"));
  const auto destroy = reinterpret_cast<PFN_vkDestroyBuffer>(get_proc(ctx.device(), "vkDestroyBuffer"));
  ASSERT_TRUE(create && destroy);
  if (create(ctx.device(), &info, nullptr, &buf) == VK_SUCCESS && buf) destroy(ctx.device(), buf, nullptr);
  dlclose(loader);
  EXPECT_GE(ctx.validation_errors(), 1u);
}

// Synchronization validation must be on, or leaving out barriers would go unchecked: two fills of one
// buffer recorded by hand with no barrier between them are a write-after-write hazard it reports.
TEST(ValidationTest, MissingBarriersAreCounted) {
  FLOW4D_REQUIRE_VULKAN();
  vk::Context ctx({.validation = true, .runtime = test::runtime()});
  vk::Buffer target(ctx, 4096);
  void* loader = dlopen("libvulkan.so.1", RTLD_NOW | RTLD_LOCAL);
  ASSERT_NE(loader, nullptr);
  const auto get_proc = reinterpret_cast<PFN_vkGetDeviceProcAddr>(dlsym(loader, "vkGetDeviceProcAddr"));
  ASSERT_NE(get_proc, nullptr);
  auto fn = [&](const char* name) { return get_proc(ctx.device(), name); };
  const auto allocate = reinterpret_cast<PFN_vkAllocateCommandBuffers>(fn("vkAllocateCommandBuffers"));
  const auto begin = reinterpret_cast<PFN_vkBeginCommandBuffer>(fn("vkBeginCommandBuffer"));
  const auto fill = reinterpret_cast<PFN_vkCmdFillBuffer>(fn("vkCmdFillBuffer"));
  const auto end = reinterpret_cast<PFN_vkEndCommandBuffer>(fn("vkEndCommandBuffer"));
  const auto release = reinterpret_cast<PFN_vkFreeCommandBuffers>(fn("vkFreeCommandBuffers"));
  ASSERT_TRUE(allocate && begin && fill && end && release);
  VkCommandBufferAllocateInfo alloc{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
  alloc.commandPool = ctx.command_pool();
  alloc.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
  alloc.commandBufferCount = 1;
  VkCommandBuffer cb = VK_NULL_HANDLE;
  ASSERT_EQ(allocate(ctx.device(), &alloc, &cb), VK_SUCCESS);
  VkCommandBufferBeginInfo info{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
  ASSERT_EQ(begin(cb, &info), VK_SUCCESS);
  std::fprintf(stderr, "[expected] the next validation error (a write-after-write hazard) is provoked on purpose:\n");
  fill(cb, target.handle(), 0, 4096, 1);
  fill(cb, target.handle(), 0, 4096, 2);
  end(cb);
  release(ctx.device(), ctx.command_pool(), 1, &cb);
  dlclose(loader);
  EXPECT_GE(ctx.validation_errors(), 1u);
}

}  // namespace
}  // namespace flow4d
