// One palvold per journal: an exclusive flock(2) on FILE.lock, taken before the journal is read
// and held for the process's life. The journal itself is replaced by rename on rotation, so the
// lock is on a file beside it that never moves. The kernel drops the lock when the holder exits,
// however it exits, so a lock file left by a killed process does not block the next start.
#pragma once

#include "palvol/base/result.hpp"
#include "palvol/platform/unique_fd.hpp"

#include <filesystem>

namespace palvol::daemon {

// The lock file of the journal at `journal`: journal + ".lock".
[[nodiscard]] std::filesystem::path journal_lock_path(const std::filesystem::path& journal);

// Takes the lock without waiting and writes this process's pid into the file; the descriptor
// holds the lock until it is closed. Refused when another process holds it: the message names
// the lock file and the holder's pid.
[[nodiscard]] Result<UniqueFd> lock_journal(const std::filesystem::path& journal);

}  // namespace palvol::daemon
