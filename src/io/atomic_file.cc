// No partial outputs (SPEC section 4): temporary file in the same folder, then rename(2), which
// replaces the destination atomically on POSIX file systems.
#include "lasersnap/io/atomic_file.h"

#include <unistd.h>

#include <atomic>
#include <exception>
#include <string>
#include <system_error>

#include <opencv2/core.hpp>

#include "lasersnap/core/error.h"

namespace lasersnap {
namespace fs = std::filesystem;

namespace {

// ".<stem>.lstmp-<pid>-<n><ext>" beside `path`: hidden, unique within and across processes, and
// it keeps the extension so writers that pick the format from the name (cv::imwrite) still work.
fs::path TemporaryPathFor(const fs::path& path) {
  static std::atomic<unsigned long> counter{0};
  // Appended piecewise: GCC 12 at -O3 warns (-Wrestrict, a false positive) on "." + string.
  std::string name(1, '.');
  name.append(path.stem().string());
  name.append(".lstmp-");
  name.append(std::to_string(::getpid()));
  name.push_back('-');
  name.append(std::to_string(counter++));
  name.append(path.extension().string());
  return path.parent_path() / name;
}

fs::path FolderOf(const fs::path& path) {
  return path.parent_path().empty() ? fs::path(".") : path.parent_path();
}

// The folder of `path` must exist; the path itself must not be a folder.
void CheckFolderExists(const fs::path& path) {
  std::error_code ec;
  const fs::path folder = FolderOf(path);
  if (!fs::is_directory(folder, ec)) {
    ThrowBadInput("cannot write '" + path.string() + "': folder '" + folder.string() +
                  "' does not exist; create it first");
  }
  if (fs::is_directory(path, ec)) {
    ThrowBadInput("cannot write '" + path.string() + "': a folder of that name exists");
  }
}

void RemoveQuietly(const fs::path& path) {
  std::error_code ec;
  fs::remove(path, ec);
}

// What the write callback threw, as a one-line reason.
std::string DescribeCurrentException() {
  try {
    throw;
  } catch (const cv::Exception& e) {
    return "OpenCV: " + e.err;
  } catch (const std::exception& e) {
    return e.what();
  } catch (...) {
    return "unknown error";
  }
}

}  // namespace

void WriteFileAtomically(const fs::path& path,
                         const std::function<void(const fs::path& tmp_path)>& write) {
  CheckFolderExists(path);
  const fs::path tmp = TemporaryPathFor(path);
  try {
    write(tmp);
  } catch (const Error&) {
    RemoveQuietly(tmp);
    throw;
  } catch (const Cancelled&) {
    RemoveQuietly(tmp);
    throw;
  } catch (...) {
    const std::string why = DescribeCurrentException();
    RemoveQuietly(tmp);
    throw Error(ExitCode::kOther, "cannot write '" + path.string() + "': " + why);
  }
  std::error_code ec;
  if (!fs::is_regular_file(tmp, ec)) {
    RemoveQuietly(tmp);
    throw Error(ExitCode::kOther, "cannot write '" + path.string() + "': nothing was written");
  }
  fs::rename(tmp, path, ec);
  if (ec) {
    RemoveQuietly(tmp);
    throw Error(ExitCode::kOther, "cannot write '" + path.string() + "': " + ec.message());
  }
}

AtomicFileSet::~AtomicFileSet() {
  if (committed_) return;
  for (const auto& [tmp, final_path] : files_) RemoveQuietly(tmp);
}

fs::path AtomicFileSet::Add(const fs::path& final_path) {
  if (committed_) throw Error(ExitCode::kOther, "AtomicFileSet::Add after Commit");
  for (const auto& [tmp, existing] : files_) {
    if (existing == final_path) {
      throw Error(ExitCode::kOther, "output file '" + final_path.string() + "' is written twice");
    }
  }
  CheckFolderExists(final_path);
  fs::path tmp = TemporaryPathFor(final_path);
  files_.emplace_back(tmp, final_path);
  return tmp;
}

void AtomicFileSet::Commit() {
  if (committed_) return;
  std::error_code ec;
  // Everything must have been written before anything is replaced.
  for (const auto& [tmp, final_path] : files_) {
    if (!fs::is_regular_file(tmp, ec)) {
      throw Error(ExitCode::kOther,
                  "cannot write '" + final_path.string() + "': nothing was written");
    }
    if (fs::is_directory(final_path, ec)) {
      throw Error(ExitCode::kOther,
                  "cannot write '" + final_path.string() + "': a folder of that name exists");
    }
  }
  // Keep a hard link (or copy) of each file about to be replaced so a failed rename half-way
  // can restore the previous set: the files appear together or not at all.
  std::vector<fs::path> backups(files_.size());
  std::vector<bool> had_old(files_.size(), false);
  auto drop_backups = [&]() {
    for (const fs::path& b : backups) {
      if (!b.empty()) RemoveQuietly(b);
    }
  };
  for (size_t i = 0; i < files_.size(); ++i) {
    const fs::path& final_path = files_[i].second;
    if (!fs::exists(final_path, ec)) continue;
    had_old[i] = true;
    backups[i] = TemporaryPathFor(final_path);
    fs::create_hard_link(final_path, backups[i], ec);
    if (ec) fs::copy_file(final_path, backups[i], ec);
    if (ec) {
      drop_backups();
      throw Error(ExitCode::kOther, "cannot replace '" + final_path.string() + "': " + ec.message());
    }
  }
  for (size_t i = 0; i < files_.size(); ++i) {
    fs::rename(files_[i].first, files_[i].second, ec);
    if (!ec) continue;
    const std::string why = ec.message();
    for (size_t j = 0; j < i; ++j) {  // roll back what was already renamed
      if (had_old[j]) {
        fs::rename(backups[j], files_[j].second, ec);
        backups[j].clear();
      } else {
        RemoveQuietly(files_[j].second);
      }
    }
    drop_backups();
    for (size_t j = i; j < files_.size(); ++j) RemoveQuietly(files_[j].first);
    committed_ = true;  // nothing left to clean up
    throw Error(ExitCode::kOther, "cannot write '" + files_[i].second.string() + "': " + why);
  }
  drop_backups();
  committed_ = true;
}

void CheckOutputPathWritable(const fs::path& path, const std::string& option_name) {
  std::error_code ec;
  const fs::path folder = FolderOf(path);
  const std::string prefix = option_name.empty() ? "" : option_name + ": ";
  if (!fs::exists(folder, ec)) {
    ThrowBadInput(prefix + "folder '" + folder.string() + "' of '" + path.string() +
                  "' does not exist; create it first");
  }
  if (!fs::is_directory(folder, ec)) {
    ThrowBadInput(prefix + "'" + folder.string() + "' is not a folder");
  }
  if (::access(folder.c_str(), W_OK) != 0) {
    ThrowBadInput(prefix + "folder '" + folder.string() + "' is not writable");
  }
  if (fs::is_directory(path, ec)) {
    ThrowBadInput(prefix + "'" + path.string() + "' is a folder; give a file name");
  }
}

}  // namespace lasersnap
