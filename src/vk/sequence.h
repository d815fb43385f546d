#pragma once
// A recorded chain of GPU work submitted at once (Kompute's "Sequence"): dispatches, copies and fills,
// with a barrier inserted wherever a command would race with one recorded since the last barrier (it reads
// a buffer they write, or writes one they read or write; a shader's `readonly` bindings count as reads), so
// commands that only share inputs may overlap, and timestamps around every dispatch so the chain comes back
// with its per-dispatch GPU times.
#include <volk.h>

#include <chrono>
#include <cstdint>
#include <initializer_list>
#include <memory>
#include <string>
#include <unordered_set>
#include <vector>

#include "vk/buffer.h"

namespace flow4d::vk {

class Context;
class Kernel;

struct DispatchTiming {
  std::string name;                   // the op's own name ("sparse conv", "sort", ...)
  std::string stage, layer;           // what the caller was doing (Sequence::set_stage)
  uint64_t start_ns = 0, end_ns = 0;  // device clock, relative to the first timestamp of the submission
  uint64_t ns() const { return end_ns - start_ns; }
};

class Sequence {
 public:
  explicit Sequence(Context& ctx);
  ~Sequence();
  Sequence(const Sequence&) = delete;
  Sequence& operator=(const Sequence&) = delete;

  // groups = workgroup counts. `push` is copied into push constants (at most kMaxPushBytes).
  void dispatch(Kernel& kernel, std::initializer_list<BufferRange> bindings, const void* push, uint32_t push_bytes,
                uint32_t gx, uint32_t gy = 1, uint32_t gz = 1, std::string name = {});
  template <class P>
  void dispatch(Kernel& kernel, std::initializer_list<BufferRange> bindings, const P& push, uint32_t gx,
                uint32_t gy = 1, uint32_t gz = 1, std::string name = {}) {
    dispatch(kernel, bindings, &push, sizeof(P), gx, gy, gz, std::move(name));
  }
  // One invocation per item over `items` (kernel's local_size_x per workgroup), folding workgroups that
  // exceed maxComputeWorkGroupCount[0] into y; shaders use flat_index() from common/index.glsl.
  template <class P>
  void dispatch_items(Kernel& kernel, std::initializer_list<BufferRange> bindings, const P& push, uint64_t items,
                      std::string name = {}) {
    uint32_t gx, gy;
    grid_for(kernel, items, &gx, &gy);
    if (gx) dispatch(kernel, bindings, &push, sizeof(P), gx, gy, 1, std::move(name));
  }
  // The same for a kernel without push constants.
  void dispatch_items(Kernel& kernel, std::initializer_list<BufferRange> bindings, uint64_t items,
                      std::string name = {}) {
    uint32_t gx, gy;
    grid_for(kernel, items, &gx, &gy);
    if (gx) dispatch(kernel, bindings, nullptr, 0, gx, gy, 1, std::move(name));
  }

  // `groups` workgroups, folded into y past maxComputeWorkGroupCount[0]; shaders use flat_group() from
  // common/flat_group.glsl and return when it is >= the group count they are given.
  template <class P>
  void dispatch_groups(Kernel& kernel, std::initializer_list<BufferRange> bindings, const P& push, uint64_t groups,
                       std::string name = {}) {
    uint32_t gx, gy;
    fold_groups(kernel, groups, &gx, &gy);
    if (gx) dispatch(kernel, bindings, &push, sizeof(P), gx, gy, 1, std::move(name));
  }

  void copy(Buffer& src, Buffer& dst, uint64_t bytes, uint64_t src_offset = 0, uint64_t dst_offset = 0);
  // Host data into `dst` as part of this submission, in recording order, without a wait of its own: the
  // bytes copied to input()'s place (a mapped buffer no recorded command uses is written at once;
  // otherwise a host-visible scratch buffer that a recorded copy moves them from).
  void upload(Buffer& dst, const void* src, uint64_t bytes, uint64_t dst_offset = 0);
  // Where the caller writes `bytes` that reach `dst` at this point of the recording, like upload() without
  // the copy from the caller's memory. The place stays valid as long as the recording: before a replay()
  // the caller writes the next sample's bytes there, so a kept command buffer runs on new data.
  void* input(Buffer& dst, uint64_t bytes, uint64_t dst_offset = 0);
  void fill(Buffer& dst, uint32_t value, uint64_t bytes = VK_WHOLE_SIZE, uint64_t offset = 0);

  // Labels the dispatches recorded from now on, for per-stage and per-layer profiles.
  void set_stage(std::string stage, std::string layer = {}) {
    stage_ = std::move(stage);
    layer_ = std::move(layer);
  }

  // A temporary buffer that lives until the end of the next run(): ops use it for intermediates. It is
  // gone once run() returns, so anything the host reads afterwards must be a Buffer of its own.
  Buffer& scratch(uint64_t bytes, bool host_visible = false);
  // Takes a buffer the caller made before a run() into the same keeping: released after the next run().
  Buffer& adopt(std::unique_ptr<Buffer> buffer);

  // Submits what was recorded and waits; the Sequence can then record again. Timings of successive
  // run()s accumulate (each submission placed after the previous one) until clear_timings().
  void run() { run(false); }
  // `keep`: the command buffer, its descriptor sets, scratch buffers and input places stay after the run
  // instead of being reset, so replay() can submit the same commands again. A kept Sequence records no more.
  void run(bool keep);
  // Submits the kept command buffer again and waits (one host wait); its dispatches' timings are added
  // as run()'s are, and its work counted again in the Context's counters.
  void replay();
  bool kept() const { return kept_; }
  // Host waits this Sequence has made (run()s and replay()s).
  int submissions() const { return submissions_; }
  const std::vector<DispatchTiming>& timings() const { return timings_; }
  void clear_timings() { timings_.clear(); }
  Context& context() const { return ctx_; }
  size_t recorded() const { return names_.size(); }
  // Host time from each submission's first command to its submit, summed over run()s: the recording a
  // command buffer replayed instead would save (with the host work between commands, such as uploads).
  double recording_ms() const { return recording_ms_; }

 private:
  void begin_if_needed();
  void submit_and_wait();
  void read_timings();
  void reset_recording();
  struct Access {
    VkBuffer buffer;
    bool writes;
  };
  void track(const std::vector<Access>& accesses);
  void grid_for(const Kernel& k, uint64_t items, uint32_t* gx, uint32_t* gy) const;
  void fold_groups(const Kernel& k, uint64_t groups, uint32_t* gx, uint32_t* gy) const;
  VkDescriptorSet allocate_set(const Kernel& k);
  uint32_t next_query();

  Context& ctx_;
  VkCommandBuffer cb_ = VK_NULL_HANDLE;
  VkFence fence_ = VK_NULL_HANDLE;
  bool recording_ = false;
  bool kept_ = false;
  int submissions_ = 0;
  uint64_t dispatches_ = 0, barriers_ = 0, transfers_ = 0;  // recorded since the last reset, for replays' counts
  std::chrono::steady_clock::time_point recording_since_;
  double recording_ms_ = 0;
  std::vector<VkDescriptorPool> pools_;
  uint32_t sets_in_last_pool_ = 0;
  std::vector<VkQueryPool> query_pools_;
  uint32_t queries_used_ = 0;
  std::unordered_set<VkBuffer> read_, written_;  // buffers commands since the last barrier read / write
  std::unordered_set<VkBuffer> recorded_;        // every buffer the commands not yet run use (Context is told)
  void release_recorded();
  struct Label {
    std::string name, stage, layer;
  };
  std::vector<Label> names_;  // dispatch labels in recording order
  std::string stage_, layer_;
  std::vector<DispatchTiming> timings_;
  std::vector<std::unique_ptr<Buffer>> scratch_;
};

}  // namespace flow4d::vk
