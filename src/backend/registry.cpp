// The one list of backends. A new backend is a class implementing backend::Backend in this folder and
// one row here.
#include "backend/backend.h"
#include "backend/backends.h"
#include "flow4d/error.h"

namespace flow4d::backend {

namespace {

struct Entry {
  const char* name;
  bool fp16;  // can store the network in float16
  std::unique_ptr<Backend> (*make)(const model::ModelGraph&, const BackendOptions&);
};

constexpr Entry kBackends[] = {
    {"vulkan", true, make_vulkan_backend},
    {"cpu", false, make_cpu_backend},
    {"pose", false, make_pose_backend},
};

const Entry& entry(const std::string& name) {
  for (const Entry& e : kBackends)
    if (name == e.name) return e;
  std::string names;
  for (const Entry& e : kBackends) names += std::string(names.empty() ? "" : ", ") + e.name;
  throw Error("unknown backend '" + name + "' (" + names + ")");
}

}  // namespace

std::vector<std::string> backend_names() {
  std::vector<std::string> names;
  for (const Entry& e : kBackends) names.push_back(e.name);
  return names;
}

std::unique_ptr<Backend> make_backend(const std::string& name, const model::ModelGraph& graph,
                                      const BackendOptions& options) {
  const Entry& e = entry(name);
  if (options.fp16 && !e.fp16) throw Error("precision fp16 is a Vulkan path; the " + name + " backend runs fp32");
  return e.make(graph, options);
}

}  // namespace flow4d::backend
