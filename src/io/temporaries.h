#pragma once
// The temporaries behind io/output_path.h: exclusive creation under unguessable names, publishing without
// replacing, and removing what dead processes left. A temporary of `path` is named
//   <path>.partial.<pid>.<8 hex digits>.<host>
// so that a writer can tell, on the same host, that the process which made one is gone.
#include <string>

#include "io/output_path.h"

namespace flow4d::io {

std::string temporary_name(const std::string& path);  // a fresh name (not created)

// Creates a new temporary of `path` (O_CREAT | O_EXCL | O_NOFOLLOW, retried under other names): the file
// descriptor and its name, or -1 with errno set.
int create_exclusive(const std::string& path, std::string* name);
bool create_exclusive_directory(const std::string& path, std::string* name);  // false with errno set

// Removes the temporaries in `path`'s directory (of any output) whose process is gone, on the first call for
// that directory in this process (same host only: a pid means nothing elsewhere).
void reap_stale_temporaries(const std::string& path);

// rename(from, to) that fails with EEXIST instead of replacing `to`: 0 or an errno.
int publish_no_replace(const std::string& from, const std::string& to);

// Where a write to `path` lands: through a symlink, the file it names, when replacing.
std::string publish_target(const std::string& path, Existing existing);

// Gives `fd` the permission bits (and, for root, the owner) of the file at `path`, if there is one.
void keep_permissions_of(const std::string& path, int fd);

}  // namespace flow4d::io
