#include "vk/kernel.h"

#include <algorithm>
#include <bit>
#include <map>
#include <set>

#include "vk/check.h"
#include "vk/context.h"
#include "vk/pipeline_cache.h"
#include "vk/shader_registry.h"

namespace flow4d::vk {

namespace {

const shaders::EmbeddedShader& find_shader(const std::string& name) {
  for (const auto& s : shaders::all())
    if (name == s.name) return s;
  std::string known;
  for (const auto& s : shaders::all()) known += std::string(known.empty() ? "" : ", ") + s.name;
  throw Error("no embedded shader named '" + name + "' (built in: " + known + ")");
}

// SPIR-V opcodes and decorations read by reflect().
enum : uint32_t {
  OpExecutionMode = 16,
  OpTypeInt = 21,
  OpTypeFloat = 22,
  OpTypeVector = 23,
  OpTypeArray = 28,
  OpTypeStruct = 30,
  OpTypePointer = 32,
  OpConstant = 43,
  OpConstantComposite = 44,
  OpSpecConstant = 50,
  OpSpecConstantComposite = 51,
  OpVariable = 59,
  OpDecorate = 71,
  OpMemberDecorate = 72,
  ModeLocalSize = 17,
  DecSpecId = 1,
  DecArrayStride = 6,
  DecBuiltIn = 11,
  DecNonWritable = 24,
  DecBinding = 33,
  DecDescriptorSet = 34,
  DecOffset = 35,
  BuiltInWorkgroupSize = 25,
  StorageClassUniform = 2,
  StorageClassPushConstant = 9,
};

// The bytes of the push-constant block: the end of its last member (its Offset plus its size), for the
// scalar, vector and array members push blocks here use; 0 (unknown) for anything else.
struct PushReader {
  std::map<uint32_t, uint32_t> scalar_bytes, array_stride;                // type -> bytes; array type -> stride
  std::map<uint32_t, std::pair<uint32_t, uint32_t>> vector_of, array_of;  // -> (component type, count / length id)
  std::map<uint32_t, std::vector<uint32_t>> members_of;                   // struct -> member types
  std::map<std::pair<uint32_t, uint32_t>, uint32_t> offset_of;            // (struct, member) -> Offset
  std::map<uint32_t, uint32_t> pushed_type;                               // PushConstant pointer -> pointee
  uint32_t block = 0;

  void read(uint32_t op, const uint32_t* w, uint32_t n) {
    if ((op == OpTypeInt || op == OpTypeFloat) && n >= 3) scalar_bytes[w[1]] = w[2] / 8;
    if (op == OpTypeVector && n >= 4) vector_of[w[1]] = {w[2], w[3]};
    if (op == OpTypeArray && n >= 4) array_of[w[1]] = {w[2], w[3]};
    if (op == OpTypeStruct && n >= 2) members_of[w[1]] = std::vector<uint32_t>(w + 2, w + n);
    if (op == OpDecorate && n >= 4 && w[2] == DecArrayStride) array_stride[w[1]] = w[3];
    if (op == OpMemberDecorate && n >= 5 && w[3] == DecOffset) offset_of[{w[1], w[2]}] = w[4];
    if (op == OpTypePointer && n >= 4 && w[2] == StorageClassPushConstant) pushed_type[w[1]] = w[3];
    if (op == OpVariable && n >= 4 && w[3] == StorageClassPushConstant && pushed_type.count(w[1]))
      block = pushed_type[w[1]];
  }
  uint32_t bytes_of(uint32_t type, const std::map<uint32_t, uint32_t>& constants) const {
    if (auto s = scalar_bytes.find(type); s != scalar_bytes.end()) return s->second;
    if (auto v = vector_of.find(type); v != vector_of.end())
      return bytes_of(v->second.first, constants) * v->second.second;
    auto a = array_of.find(type);
    auto stride = array_stride.find(type);
    auto length = a == array_of.end() ? constants.end() : constants.find(a->second.second);
    return stride == array_stride.end() || length == constants.end() ? 0 : stride->second * length->second;
  }
  uint32_t size(const std::map<uint32_t, uint32_t>& constants) const {
    const auto members = members_of.find(block);
    if (members == members_of.end()) return 0;
    uint32_t end = 0;
    for (uint32_t m = 0; m < members->second.size(); ++m) {
      const auto offset = offset_of.find({block, m});
      const uint32_t bytes = bytes_of(members->second[m], constants);
      if (offset == offset_of.end() || bytes == 0) return 0;
      end = std::max(end, offset->second + bytes);
    }
    return end;
  }
};

// Which variables (by binding) the shader may write: a binding is read-only when its variable, or every
// member of the block it points to, is decorated NonWritable (glslang's `readonly` does the latter).
struct WritesReader {
  std::map<uint32_t, uint32_t> binding_of, pointee_of,
      type_of;                              // variable -> binding; pointer -> type; variable -> pointer
  std::map<uint32_t, uint32_t> members_of;  // struct -> member count
  std::map<uint32_t, std::set<uint32_t>> nonwritable_members;  // struct -> members decorated NonWritable
  std::set<uint32_t> nonwritable;                              // variables decorated NonWritable
  std::set<uint32_t> uniform;                                  // variables in the Uniform storage class

  void read(uint32_t op, const uint32_t* w, uint32_t n) {
    if (op == OpDecorate && n >= 4 && w[2] == DecBinding) binding_of[w[1]] = w[3];
    if (op == OpDecorate && n >= 3 && w[2] == DecNonWritable) nonwritable.insert(w[1]);
    if (op == OpMemberDecorate && n >= 4 && w[3] == DecNonWritable) nonwritable_members[w[1]].insert(w[2]);
    if (op == OpTypeStruct && n >= 2) members_of[w[1]] = n - 2;
    if (op == OpTypePointer && n >= 4) pointee_of[w[1]] = w[3];
    if (op == OpVariable && n >= 4) type_of[w[2]] = w[1];
    // SPIR-V 1.3+ (our vulkan1.2 target) puts storage buffers in StorageBuffer and uniform blocks in Uniform.
    if (op == OpVariable && n >= 4 && w[3] == StorageClassUniform) uniform.insert(w[2]);
  }
  bool writable(uint32_t variable) const {
    if (nonwritable.count(variable)) return false;
    const auto pointer = type_of.find(variable);
    if (pointer == type_of.end()) return true;
    const auto block = pointee_of.find(pointer->second);
    if (block == pointee_of.end()) return true;
    const auto members = members_of.find(block->second);
    const auto marked = nonwritable_members.find(block->second);
    return members == members_of.end() || members->second == 0 || marked == nonwritable_members.end() ||
           marked->second.size() < members->second;
  }
  std::vector<bool> per_binding(uint32_t count) const {
    std::vector<bool> out(count, false);
    for (const auto& [variable, binding] : binding_of)
      if (binding < count && writable(variable) && !uniform.count(variable)) out[binding] = true;
    return out;
  }
  std::vector<bool> uniform_bindings(uint32_t count) const {
    std::vector<bool> out(count, false);
    for (const auto& [variable, binding] : binding_of)
      if (binding < count && uniform.count(variable)) out[binding] = true;
    return out;
  }
};

}  // namespace

ShaderInterface reflect(const uint32_t* words, size_t count, const std::string& name) {
  if (count < 5 || words[0] != 0x07230203u) throw Error("shader " + name + " is not SPIR-V");
  ShaderInterface out;
  std::set<uint32_t> bindings;
  std::map<uint32_t, uint32_t> spec_id_of, value_of;  // result id -> SpecId / literal value
  std::map<uint32_t, std::vector<uint32_t>> composite_of;
  uint32_t workgroup_size_id = 0;
  WritesReader writes;
  PushReader push;
  for (size_t i = 5; i < count;) {
    const uint32_t op = words[i] & 0xffff, n = words[i] >> 16;
    if (n == 0 || i + n > count) throw Error("shader " + name + ": malformed SPIR-V");
    const uint32_t* w = words + i;
    writes.read(op, w, n);
    push.read(op, w, n);
    if (op == OpExecutionMode && n >= 6 && w[2] == ModeLocalSize) {
      for (int a = 0; a < 3; ++a) out.local_size[a] = w[3 + a];
    } else if (op == OpDecorate && n >= 3) {
      if (w[2] == DecBinding) bindings.insert(w[3]);
      if (w[2] == DecDescriptorSet && w[3] != 0) throw Error("shader " + name + " uses a descriptor set other than 0");
      if (w[2] == DecSpecId) spec_id_of[w[1]] = w[3];
      if (w[2] == DecBuiltIn && w[3] == BuiltInWorkgroupSize) workgroup_size_id = w[1];
    } else if ((op == OpConstant || op == OpSpecConstant) && n >= 4) {
      value_of[w[2]] = w[3];
    } else if ((op == OpConstantComposite || op == OpSpecConstantComposite) && n >= 3) {
      composite_of[w[2]] = std::vector<uint32_t>(w + 3, w + n);
    }
    i += n;
  }
  if (!bindings.empty()) {
    out.bindings = *bindings.rbegin() + 1;
    if (bindings.size() != out.bindings) throw Error("shader " + name + ": bindings must be numbered 0..n-1");
  }
  out.writes = writes.per_binding(out.bindings);
  out.uniform = writes.uniform_bindings(out.bindings);
  out.push_bytes = push.size(value_of);
  if (workgroup_size_id && composite_of.count(workgroup_size_id)) {
    const auto& parts = composite_of[workgroup_size_id];
    for (size_t a = 0; a < 3 && a < parts.size(); ++a) {
      out.local_size[a] = value_of.count(parts[a]) ? value_of[parts[a]] : 1;
      if (spec_id_of.count(parts[a])) out.local_size_spec_id[a] = static_cast<int>(spec_id_of[parts[a]]);
    }
  }
  return out;
}

Kernel::Kernel(Context& ctx, const std::string& shader, const std::vector<uint32_t>& given) : ctx_(ctx), name_(shader) {
  const auto& blob = find_shader(shader);
  const ShaderInterface iface = reflect(blob.words, blob.word_count, shader);
  // Map entries: spec[i] -> constant i; the automatic local size, if used, goes to kAutoLocalSizeId.
  std::vector<uint32_t> spec = given;
  std::vector<uint32_t> ids(given.size());
  for (uint32_t i = 0; i < ids.size(); ++i) ids[i] = i;
  if (iface.local_size_spec_id[0] == int(kAutoLocalSizeId) && given.size() <= kAutoLocalSizeId) {
    spec.push_back(std::min(kAutoLocalSize, std::bit_floor(std::max(ctx.limits().max_workgroup_invocations, 1u))));
    ids.push_back(kAutoLocalSizeId);
  }
  bindings_ = iface.bindings;
  writes_ = iface.writes;
  uniform_ = iface.uniform;
  push_bytes_ = iface.push_bytes;
  for (int a = 0; a < 3; ++a) {
    local_size_[a] = iface.local_size[a];
    for (size_t i = 0; i < ids.size(); ++i)
      if (iface.local_size_spec_id[a] == int(ids[i])) local_size_[a] = spec[i];
  }
  const uint64_t invocations = uint64_t(local_size_[0]) * local_size_[1] * local_size_[2];
  if (invocations == 0 || invocations > ctx.limits().max_workgroup_invocations)
    throw Error("kernel " + shader + ": workgroup of " + std::to_string(invocations) +
                " invocations exceeds the device limit of " + std::to_string(ctx.limits().max_workgroup_invocations));

  VkDevice dev = ctx.device();
  VkShaderModuleCreateInfo module_info{VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO};
  module_info.codeSize = blob.word_count * sizeof(uint32_t);
  module_info.pCode = blob.words;
  FLOW4D_VK(vkCreateShaderModule(dev, &module_info, nullptr, &module_));

  std::vector<VkDescriptorSetLayoutBinding> layout_bindings(bindings_);
  for (uint32_t b = 0; b < bindings_; ++b)
    layout_bindings[b] = {b, descriptor_type(b), 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr};
  VkDescriptorSetLayoutCreateInfo set_info{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO};
  set_info.bindingCount = bindings_;
  set_info.pBindings = layout_bindings.data();
  FLOW4D_VK(vkCreateDescriptorSetLayout(dev, &set_info, nullptr, &set_layout_));

  VkPushConstantRange push{VK_SHADER_STAGE_COMPUTE_BIT, 0, kMaxPushBytes};
  VkPipelineLayoutCreateInfo layout_info{VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO};
  layout_info.setLayoutCount = 1;
  layout_info.pSetLayouts = &set_layout_;
  layout_info.pushConstantRangeCount = 1;
  layout_info.pPushConstantRanges = &push;
  FLOW4D_VK(vkCreatePipelineLayout(dev, &layout_info, nullptr, &layout_));

  std::vector<VkSpecializationMapEntry> entries(spec.size());
  for (uint32_t i = 0; i < spec.size(); ++i) entries[i] = {ids[i], i * 4u, 4};
  VkSpecializationInfo spec_info{static_cast<uint32_t>(entries.size()), entries.data(), spec.size() * 4, spec.data()};
  VkComputePipelineCreateInfo info{VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO};
  info.stage = {VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO};
  info.stage.stage = VK_SHADER_STAGE_COMPUTE_BIT;
  info.stage.module = module_;
  info.stage.pName = "main";
  info.stage.pSpecializationInfo = spec.empty() ? nullptr : &spec_info;
  info.layout = layout_;
  FLOW4D_VK(vkCreateComputePipelines(dev, ctx.pipeline_cache().handle(), 1, &info, nullptr, &pipeline_));
  ctx.pipeline_cache().note_pipeline_built();
}

Kernel::~Kernel() {
  VkDevice dev = ctx_.device();
  if (pipeline_) vkDestroyPipeline(dev, pipeline_, nullptr);
  if (layout_) vkDestroyPipelineLayout(dev, layout_, nullptr);
  if (set_layout_) vkDestroyDescriptorSetLayout(dev, set_layout_, nullptr);
  if (module_) vkDestroyShaderModule(dev, module_, nullptr);
}

}  // namespace flow4d::vk
