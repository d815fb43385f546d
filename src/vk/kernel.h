#pragma once
// A compute pipeline built from one embedded shader and its specialization constants (Kompute's
// "Algorithm"). Its bindings are the shader's storage buffers and uniform blocks, read from the SPIR-V; push constants may use
// up to 128 bytes, the limit every Vulkan device guarantees. Get one from Context::kernel(), which caches.
#include <volk.h>

#include <string>
#include <vector>

namespace flow4d::vk {

class Context;

inline constexpr uint32_t kMaxPushBytes = 128;
// Specialization constant id that 1-D shaders use for their local size. When the caller's spec vector
// does not reach it, the Kernel fills it with the device's best size: 256 invocations, or fewer where the
// device allows fewer (Vulkan guarantees only 128).
inline constexpr uint32_t kAutoLocalSizeId = 15;
inline constexpr uint32_t kAutoLocalSize = 256;

class Kernel {
 public:
  Kernel(Context& ctx, const std::string& shader, const std::vector<uint32_t>& spec);
  ~Kernel();
  Kernel(const Kernel&) = delete;
  Kernel& operator=(const Kernel&) = delete;

  const std::string& name() const { return name_; }
  uint32_t binding_count() const { return bindings_; }
  // Whether the shader may write binding b (false for `readonly` ones): Sequence orders commands by it.
  bool writes(uint32_t b) const { return b < writes_.size() && writes_[b]; }
  // Whether binding b is a uniform block (read-only, at most maxUniformBufferRange; where a device reads
  // data every invocation shares fastest) rather than a storage buffer.
  bool uniform(uint32_t b) const { return b < uniform_.size() && uniform_[b]; }
  VkDescriptorType descriptor_type(uint32_t b) const {
    return uniform(b) ? VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER : VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
  }
  uint32_t local_size_x() const { return local_size_[0]; }
  // The bytes of the shader's push-constant block (0: none, or a layout reflect() does not size).
  uint32_t push_bytes() const { return push_bytes_; }
  VkPipeline pipeline() const { return pipeline_; }
  VkPipelineLayout layout() const { return layout_; }
  VkDescriptorSetLayout set_layout() const { return set_layout_; }

 private:
  Context& ctx_;
  std::string name_;
  uint32_t bindings_ = 0;
  std::vector<bool> writes_, uniform_;
  uint32_t push_bytes_ = 0;
  uint32_t local_size_[3] = {1, 1, 1};
  VkShaderModule module_ = VK_NULL_HANDLE;
  VkDescriptorSetLayout set_layout_ = VK_NULL_HANDLE;
  VkPipelineLayout layout_ = VK_NULL_HANDLE;
  VkPipeline pipeline_ = VK_NULL_HANDLE;
};

// What a shader declares, read straight from its SPIR-V words (no reflection library needed).
struct ShaderInterface {
  uint32_t bindings = 0;               // storage buffers at set 0, bindings 0..n-1
  uint32_t local_size[3] = {1, 1, 1};  // literal local size, or the default of a local_size_*_id constant
  int local_size_spec_id[3] = {-1, -1, -1};
  std::vector<bool> writes;   // per binding: false where the buffer is declared readonly or uniform
  std::vector<bool> uniform;  // per binding: a uniform block (else a storage buffer)
  uint32_t push_bytes = 0;    // the push-constant block's size, 0 when none or not sized
};
ShaderInterface reflect(const uint32_t* words, size_t count, const std::string& name);

}  // namespace flow4d::vk
