#include "vk/sequence.h"

#include <cstdlib>
#include <cstring>

#include "vk/check.h"
#include "vk/context.h"
#include "vk/kernel.h"

namespace flow4d::vk {

namespace {
constexpr uint32_t kSetsPerPool = 128, kDescriptorsPerPool = kSetsPerPool * 8,
                   kUniformDescriptorsPerPool = kSetsPerPool * 2;
constexpr uint32_t kQueriesPerPool = 512;

// How long run() waits before calling the device hung. FLOW4D_GPU_TIMEOUT_S overrides (seconds).
uint64_t wait_timeout_ns(const core::RuntimeOptions& runtime) {
  const double s = runtime.gpu_timeout_s.empty() ? 0 : std::atof(runtime.gpu_timeout_s.c_str());
  return uint64_t((s > 0 ? s : 600.0) * 1e9);
}
}  // namespace

Sequence::Sequence(Context& ctx) : ctx_(ctx) {
  VkCommandBufferAllocateInfo alloc{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
  alloc.commandPool = ctx.command_pool();
  alloc.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
  alloc.commandBufferCount = 1;
  FLOW4D_VK(vkAllocateCommandBuffers(ctx.device(), &alloc, &cb_));
  VkFenceCreateInfo fence_info{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
  FLOW4D_VK(vkCreateFence(ctx.device(), &fence_info, nullptr, &fence_));
}

Sequence::~Sequence() {
  release_recorded();  // never submitted, or already run: nothing of it is in flight
  scratch_.clear();
  VkDevice dev = ctx_.device();
  if (recording_) vkEndCommandBuffer(cb_);
  for (auto p : pools_) vkDestroyDescriptorPool(dev, p, nullptr);
  for (auto q : query_pools_) vkDestroyQueryPool(dev, q, nullptr);
  if (fence_) vkDestroyFence(dev, fence_, nullptr);
  if (cb_) vkFreeCommandBuffers(dev, ctx_.command_pool(), 1, &cb_);
}

void Sequence::begin_if_needed() {
  if (recording_) return;
  if (kept_) throw Error("a kept Sequence is replayed, not recorded into");
  // Not one-time-submit: a run(keep) may be replayed.
  VkCommandBufferBeginInfo begin{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
  FLOW4D_VK(vkBeginCommandBuffer(cb_, &begin));
  for (auto q : query_pools_) vkCmdResetQueryPool(cb_, q, 0, kQueriesPerPool);
  recording_ = true;
  recording_since_ = std::chrono::steady_clock::now();
}

void Sequence::track(const std::vector<Access>& accesses) {
  bool hazard = false;
  for (const Access& a : accesses) hazard |= written_.count(a.buffer) || (a.writes && read_.count(a.buffer));
  if (hazard) {
    // Read-after-write and write-after-write need the writes made visible; write-after-read needs only the
    // execution order, which the same barrier gives.
    VkMemoryBarrier barrier{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
    barrier.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
    barrier.dstAccessMask = VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_UNIFORM_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT |
                            VK_ACCESS_TRANSFER_READ_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
    const VkPipelineStageFlags stages = VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT;
    vkCmdPipelineBarrier(cb_, stages, stages, 0, 1, &barrier, 0, nullptr, 0, nullptr);
    ++ctx_.count_work().barriers;
    ++barriers_;
    read_.clear();
    written_.clear();
  }
  for (const Access& a : accesses) {
    (a.writes ? written_ : read_).insert(a.buffer);
    if (recorded_.insert(a.buffer).second) ctx_.note_recorded(a.buffer, +1);
  }
}

void Sequence::release_recorded() {
  for (VkBuffer b : recorded_) ctx_.note_recorded(b, -1);
  recorded_.clear();
}

VkDescriptorSet Sequence::allocate_set(const Kernel& k) {
  for (int attempt = 0; attempt < 2; ++attempt) {
    if (!pools_.empty() && sets_in_last_pool_ < kSetsPerPool) {
      VkDescriptorSetAllocateInfo info{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO};
      info.descriptorPool = pools_.back();
      info.descriptorSetCount = 1;
      VkDescriptorSetLayout layout = k.set_layout();
      info.pSetLayouts = &layout;
      VkDescriptorSet set;
      VkResult r = vkAllocateDescriptorSets(ctx_.device(), &info, &set);
      if (r == VK_SUCCESS) {
        ++sets_in_last_pool_;
        return set;
      }
      if (r != VK_ERROR_OUT_OF_POOL_MEMORY && r != VK_ERROR_FRAGMENTED_POOL) check(r, "vkAllocateDescriptorSets");
    }
    const VkDescriptorPoolSize sizes[] = {{VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, kDescriptorsPerPool},
                                          {VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER, kUniformDescriptorsPerPool}};
    VkDescriptorPoolCreateInfo pool_info{VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
    pool_info.maxSets = kSetsPerPool;
    pool_info.poolSizeCount = 2;
    pool_info.pPoolSizes = sizes;
    VkDescriptorPool pool;
    FLOW4D_VK(vkCreateDescriptorPool(ctx_.device(), &pool_info, nullptr, &pool));
    pools_.push_back(pool);
    sets_in_last_pool_ = 0;
  }
  throw Error("kernel " + k.name() + " needs more descriptors than a pool holds");
}

uint32_t Sequence::next_query() {
  if (queries_used_ == query_pools_.size() * kQueriesPerPool) {
    VkQueryPoolCreateInfo info{VK_STRUCTURE_TYPE_QUERY_POOL_CREATE_INFO};
    info.queryType = VK_QUERY_TYPE_TIMESTAMP;
    info.queryCount = kQueriesPerPool;
    VkQueryPool pool;
    FLOW4D_VK(vkCreateQueryPool(ctx_.device(), &info, nullptr, &pool));
    vkCmdResetQueryPool(cb_, pool, 0, kQueriesPerPool);
    query_pools_.push_back(pool);
  }
  return queries_used_++;
}

void Sequence::grid_for(const Kernel& k, uint64_t items, uint32_t* gx, uint32_t* gy) const {
  fold_groups(k, (items + k.local_size_x() - 1) / k.local_size_x(), gx, gy);
}

void Sequence::fold_groups(const Kernel& k, uint64_t groups, uint32_t* gx, uint32_t* gy) const {
  const uint64_t max_x = ctx_.limits().max_workgroup_count[0];
  if (groups <= max_x) {
    *gx = static_cast<uint32_t>(groups);
    *gy = groups ? 1 : 0;
    return;
  }
  const uint64_t y = (groups + max_x - 1) / max_x;
  if (y > ctx_.limits().max_workgroup_count[1])
    throw Error("kernel " + k.name() + ": " + std::to_string(groups) + " workgroups exceed the device's dispatch size");
  *gx = static_cast<uint32_t>((groups + y - 1) / y);
  *gy = static_cast<uint32_t>(y);
}

namespace {
// The descriptor of binding `slot`, after checking it against the limits of its kind (storage or uniform).
VkDescriptorBufferInfo checked_binding(const Kernel& kernel, uint32_t slot, const BufferRange& b,
                                       const DeviceLimits& lim) {
  const uint64_t bytes = b.size();
  const bool uniform = kernel.uniform(slot);
  const uint64_t alignment = uniform ? lim.uniform_offset_alignment : lim.storage_offset_alignment;
  const uint64_t range = uniform ? lim.max_uniform_buffer_range : lim.max_storage_buffer_range;
  const char* kind = uniform ? "Uniform" : "Storage";
  const std::string where = "kernel " + kernel.name() + " binding " + std::to_string(slot) + ": ";
  if (b.offset % alignment)
    throw Error(where + "offset " + std::to_string(b.offset) + " is not a multiple of min" + kind +
                "BufferOffsetAlignment (" + std::to_string(alignment) + ")");
  if (bytes > range)
    throw Error(where + std::to_string(bytes) + " bytes exceed the device's max" + kind + "BufferRange (" +
                std::to_string(range) + "); bind it in ranges");
  if (b.offset > b.buffer->size() || bytes > b.buffer->size() - b.offset)
    throw Error(where + "range past the end of its buffer");
  // An empty range binds the buffer's first bytes (always allocated) so the descriptor stays valid.
  if (bytes == 0) return {b.buffer->handle(), 0, 16};
  return {b.buffer->handle(), b.offset, bytes};
}
}  // namespace

void Sequence::dispatch(Kernel& kernel, std::initializer_list<BufferRange> bindings, const void* push,
                        uint32_t push_bytes, uint32_t gx, uint32_t gy, uint32_t gz, std::string name) {
  const auto& lim = ctx_.limits();
  if (bindings.size() != kernel.binding_count())
    throw Error("kernel " + kernel.name() + " takes " + std::to_string(kernel.binding_count()) + " buffers, " +
                std::to_string(bindings.size()) + " were bound");
  if (push_bytes > kMaxPushBytes) throw Error("kernel " + kernel.name() + ": push constants over 128 bytes");
  // A host struct that differs from the shader's block in size has its fields in the wrong places too.
  if (kernel.push_bytes() && push_bytes != kernel.push_bytes())
    throw Error("kernel " + kernel.name() + ": the host pushes " + std::to_string(push_bytes) +
                " bytes of constants, the shader declares " + std::to_string(kernel.push_bytes()));
  if (gx > lim.max_workgroup_count[0] || gy > lim.max_workgroup_count[1] || gz > lim.max_workgroup_count[2])
    throw Error("kernel " + kernel.name() + ": workgroup count exceeds maxComputeWorkGroupCount");
  if (gx == 0 || gy == 0 || gz == 0) return;  // nothing to do; an empty dispatch would only add a timing row

  std::vector<VkDescriptorBufferInfo> infos;
  std::vector<Access> accesses;
  uint32_t slot = 0;
  for (const BufferRange& b : bindings) {
    infos.push_back(checked_binding(kernel, slot, b, lim));
    accesses.push_back({b.buffer->handle(), kernel.writes(slot)});
    ++slot;
  }

  begin_if_needed();
  VkDescriptorSet set = allocate_set(kernel);
  std::vector<VkWriteDescriptorSet> writes(infos.size());
  for (uint32_t i = 0; i < infos.size(); ++i) {
    writes[i] = {VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET};
    writes[i].dstSet = set;
    writes[i].dstBinding = i;
    writes[i].descriptorCount = 1;
    writes[i].descriptorType = kernel.descriptor_type(i);
    writes[i].pBufferInfo = &infos[i];
  }
  vkUpdateDescriptorSets(ctx_.device(), static_cast<uint32_t>(writes.size()), writes.data(), 0, nullptr);

  track(accesses);

  vkCmdBindPipeline(cb_, VK_PIPELINE_BIND_POINT_COMPUTE, kernel.pipeline());
  vkCmdBindDescriptorSets(cb_, VK_PIPELINE_BIND_POINT_COMPUTE, kernel.layout(), 0, 1, &set, 0, nullptr);
  if (push_bytes) {
    // Always push the full declared range so shaders never read undefined bytes.
    uint8_t block[kMaxPushBytes] = {};
    std::memcpy(block, push, push_bytes);
    vkCmdPushConstants(cb_, kernel.layout(), VK_SHADER_STAGE_COMPUTE_BIT, 0, kMaxPushBytes, block);
  }
  if (lim.timestamps) {
    const uint32_t q = next_query();
    vkCmdWriteTimestamp(cb_, VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT, query_pools_[q / kQueriesPerPool],
                        q % kQueriesPerPool);
  }
  vkCmdDispatch(cb_, gx, gy, gz);
  ++ctx_.count_work().dispatches;
  ++dispatches_;
  if (lim.timestamps) {
    const uint32_t q = next_query();
    vkCmdWriteTimestamp(cb_, VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT, query_pools_[q / kQueriesPerPool],
                        q % kQueriesPerPool);
  }
  names_.push_back({name.empty() ? kernel.name() : std::move(name), stage_, layer_});
}

void Sequence::copy(Buffer& src, Buffer& dst, uint64_t bytes, uint64_t src_offset, uint64_t dst_offset) {
  if (src_offset > src.size() || bytes > src.size() - src_offset || dst_offset > dst.size() ||
      bytes > dst.size() - dst_offset)
    throw Error("copy of " + std::to_string(bytes) + " bytes runs past the end of a buffer");
  if (bytes == 0) return;
  begin_if_needed();
  track({{src.handle(), false}, {dst.handle(), true}});
  VkBufferCopy region{src_offset, dst_offset, bytes};
  vkCmdCopyBuffer(cb_, src.handle(), dst.handle(), 1, &region);
  ++ctx_.count_work().transfers;
  ++transfers_;
}

void Sequence::fill(Buffer& dst, uint32_t value, uint64_t bytes, uint64_t offset) {
  if (bytes == VK_WHOLE_SIZE) bytes = offset <= dst.size() ? dst.size() - offset : 0;
  if (offset % 4 || bytes % 4) throw Error("fill: offset and size must be multiples of 4 bytes");
  if (offset > dst.size() || bytes > dst.size() - offset) throw Error("fill runs past the end of its buffer");
  if (bytes == 0) return;
  begin_if_needed();
  track({{dst.handle(), true}});
  vkCmdFillBuffer(cb_, dst.handle(), offset, bytes, value);
  ++ctx_.count_work().transfers;
  ++transfers_;
}

Buffer& Sequence::scratch(uint64_t bytes, bool host_visible) {
  scratch_.push_back(std::make_unique<Buffer>(ctx_, bytes, host_visible));
  return *scratch_.back();
}

Buffer& Sequence::adopt(std::unique_ptr<Buffer> buffer) {
  scratch_.push_back(std::move(buffer));
  return *scratch_.back();
}

void Sequence::upload(Buffer& dst, const void* src, uint64_t bytes, uint64_t dst_offset) {
  if (void* place = input(dst, bytes, dst_offset)) std::memcpy(place, src, bytes);
}

void* Sequence::input(Buffer& dst, uint64_t bytes, uint64_t dst_offset) {
  if (dst_offset > dst.size() || bytes > dst.size() - dst_offset)
    throw Error("an input of " + std::to_string(bytes) + " bytes runs past the end of its buffer");
  if (bytes == 0) return nullptr;
  if (dst.mapped() && !recorded_.count(dst.handle())) {
    // Written by the host before each submission, and no command recorded so far uses it: no copy needed.
    // Not tracked, so the next input to it may go in place too, until a command uses it.
    return static_cast<char*>(dst.data()) + dst_offset;
  }
  Buffer& staging = scratch(bytes, true);
  copy(staging, dst, bytes, 0, dst_offset);
  return staging.data();
}

void Sequence::run(bool keep) {
  if (kept_) throw Error("a kept Sequence is replayed, not run");
  if (!recording_) {
    scratch_.clear();
    return;
  }
  VkMemoryBarrier barrier{VK_STRUCTURE_TYPE_MEMORY_BARRIER};  // results readable through mapped memory
  barrier.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
  barrier.dstAccessMask = VK_ACCESS_HOST_READ_BIT | VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_TRANSFER_READ_BIT;
  vkCmdPipelineBarrier(
      cb_, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT,
      VK_PIPELINE_STAGE_HOST_BIT | VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT, 0, 1,
      &barrier, 0, nullptr, 0, nullptr);
  recording_ = false;
  FLOW4D_VK(vkEndCommandBuffer(cb_));
  recording_ms_ +=
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - recording_since_).count();
  submit_and_wait();
  read_timings();
  if (keep)
    kept_ = true;
  else
    reset_recording();
}

void Sequence::replay() {
  if (!kept_) throw Error("replay() needs a Sequence run with keep");
  Context::WorkCounts& work = ctx_.count_work();
  work.dispatches += dispatches_;
  work.barriers += barriers_;
  work.transfers += transfers_;
  submit_and_wait();
  read_timings();
}

void Sequence::submit_and_wait() {
  VkSubmitInfo submit{VK_STRUCTURE_TYPE_SUBMIT_INFO};
  submit.commandBufferCount = 1;
  submit.pCommandBuffers = &cb_;
  FLOW4D_VK(vkQueueSubmit(ctx_.queue(), 1, &submit, fence_));
  VkResult r = vkWaitForFences(ctx_.device(), 1, &fence_, VK_TRUE, wait_timeout_ns(ctx_.runtime()));
  ++ctx_.count_work().host_waits;
  ++submissions_;
  if (r == VK_TIMEOUT)
    throw Error("GPU work did not finish within FLOW4D_GPU_TIMEOUT_S (default 600 s) on " + ctx_.info().name);
  check(r, "vkWaitForFences");
  FLOW4D_VK(vkResetFences(ctx_.device(), 1, &fence_));
}

void Sequence::read_timings() {
  if (!ctx_.limits().timestamps || !queries_used_) {
    for (auto& n : names_) timings_.push_back({n.name, n.stage, n.layer, 0, 0});
    return;
  }
  std::vector<uint64_t> ticks(queries_used_);
  for (uint32_t p = 0; p * kQueriesPerPool < queries_used_; ++p) {
    const uint32_t n = std::min(kQueriesPerPool, queries_used_ - p * kQueriesPerPool);
    FLOW4D_VK(vkGetQueryPoolResults(ctx_.device(), query_pools_[p], 0, n, n * sizeof(uint64_t),
                                    ticks.data() + p * kQueriesPerPool, sizeof(uint64_t),
                                    VK_QUERY_RESULT_64_BIT | VK_QUERY_RESULT_WAIT_BIT));
  }
  const uint32_t bits = ctx_.limits().timestamp_valid_bits;
  const uint64_t mask = bits >= 64 ? ~0ull : ((1ull << bits) - 1);
  const double period = ctx_.limits().timestamp_period_ns;
  const uint64_t t0 = ticks[0] & mask;
  const uint64_t base = timings_.empty() ? 0 : timings_.back().end_ns;
  auto ns = [&](uint64_t t) { return base + uint64_t(double((t & mask) - t0) * period); };
  for (size_t i = 0; i < names_.size(); ++i)
    timings_.push_back({names_[i].name, names_[i].stage, names_[i].layer, ns(ticks[2 * i]), ns(ticks[2 * i + 1])});
}

void Sequence::reset_recording() {
  FLOW4D_VK(vkResetCommandBuffer(cb_, 0));
  for (auto p : pools_) vkResetDescriptorPool(ctx_.device(), p, 0);
  if (!pools_.empty()) {  // keep one pool, drop the rest
    for (size_t i = 1; i < pools_.size(); ++i) vkDestroyDescriptorPool(ctx_.device(), pools_[i], nullptr);
    pools_.resize(1);
  }
  sets_in_last_pool_ = 0;
  queries_used_ = 0;
  dispatches_ = barriers_ = transfers_ = 0;
  read_.clear();
  written_.clear();
  names_.clear();
  release_recorded();
  scratch_.clear();
}

}  // namespace flow4d::vk
