#pragma once
// The switches that change how the engine runs without changing what a model or an Engine's options
// ask for: device choice, validation and buffer poisoning for tests, caches, and the knobs that turn one
// optimisation off to measure what it buys. They are read from the environment once, at the API edge
// (src/api/runtime_environment.cpp, one field per variable), and passed down (vk::ContextOptions::runtime);
// nothing below the API layer reads the environment. Empty strings mean "not set"; each is checked, with
// the variable's name in the message, where it is used.
#include <string>

namespace flow4d::core {

struct RuntimeOptions {
  std::string device;                 // FLOW4D_DEVICE: a device index or name substring
  bool validation = false;            // FLOW4D_VALIDATION (set and not 0): the Khronos validation layer
  bool poison_buffers = false;        // FLOW4D_POISON_BUFFERS (set and not 0): new buffers hold NaNs
  std::string max_storage_range;      // FLOW4D_MAX_STORAGE_RANGE: cap the device's binding range, bytes
  std::string gpu_timeout_s;          // FLOW4D_GPU_TIMEOUT_S: seconds before a submission is called hung
  std::string pipeline_cache;         // FLOW4D_PIPELINE_CACHE: the pipeline cache file, or off
  std::string cache_dir;              // $XDG_CACHE_HOME/flow4d, else $HOME/.cache/flow4d: tuning and pipeline caches
  std::string tuning;                 // FLOW4D_TUNING: the conv tuning file
  std::string conv_variant;           // FLOW4D_CONV_VARIANT: the default conv variant by name
  std::string conv_terms;             // FLOW4D_CONV_TERMS: fused or passes
  std::string conv_order;             // FLOW4D_CONV_ORDER: sorted or natural
  std::string conv_groups;            // FLOW4D_CONV_GROUPS: spread or linear
  std::string guess_sizes;            // FLOW4D_GUESS_SIZES: 0 or 1
  std::string reuse_commands;         // FLOW4D_REUSE_COMMANDS: 0 or 1
  std::string cpu_kernels;            // FLOW4D_CPU_KERNELS: eigen or avx2
  std::string weights_dir;            // FLOW4D_WEIGHTS_DIR: where the shipped weights are (tools)
  std::string node;                   // FLOW4D_NODE: the Node.js program submissions run (tools)
  std::string arrow_dir;              // FLOW4D_ARROW_DIR: the Arrow tools for submissions (tools)
  bool malloc_tuned_by_user = false;  // GLIBC_TUNABLES sets glibc.malloc.*: leave its thresholds alone
};

}  // namespace flow4d::core
