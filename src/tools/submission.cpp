// flow4d::write_submission: the eval module's submission writer, with the logs' directories expanded and
// Node.js and the Arrow tools found as the environment says (FLOW4D_NODE, FLOW4D_ARROW_DIR).
#include "flow4d/submission.h"

#include "api/runtime_environment.h"
#include "eval/submission.h"
#include "formats/h5log.h"

namespace flow4d {

SubmissionSummary write_submission(const SubmissionOptions& options) {
  SubmissionOptions o = options;
  o.logs = io::expand_log_paths(options.logs, "submit: log");
  const core::RuntimeOptions runtime = api::runtime_options_from_environment();
  if (o.node.empty()) o.node = runtime.node;
  if (o.arrow_dir.empty()) o.arrow_dir = runtime.arrow_dir;
  return eval::write_submission(o);
}

}  // namespace flow4d
