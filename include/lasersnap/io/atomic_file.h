// No partial outputs (SPEC section 4): write to a temporary file in the same folder, then rename.
#pragma once

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

namespace lasersnap {

// Calls write(tmp_path) with a temporary path beside `path`, then renames it over `path`.
// If write throws, or the rename fails, the temporary is removed, `path` is untouched and the
// error propagates (as Error(kOther/kBadInput) with the path in the message).
void WriteFileAtomically(const std::filesystem::path& path,
                         const std::function<void(const std::filesystem::path& tmp_path)>& write);

// A set of files that must appear together (OBJ + MTL + texture): each is written to its
// temporary, and only when every write succeeded are they all renamed into place.
class AtomicFileSet {
 public:
  AtomicFileSet() = default;
  AtomicFileSet(const AtomicFileSet&) = delete;
  AtomicFileSet& operator=(const AtomicFileSet&) = delete;
  ~AtomicFileSet();  // removes temporaries not committed
  // Returns the temporary path to write `final_path` to.
  std::filesystem::path Add(const std::filesystem::path& final_path);
  // Renames every temporary into place (the last one added last).
  void Commit();

 private:
  std::vector<std::pair<std::filesystem::path, std::filesystem::path>> files_;  // tmp, final
  bool committed_ = false;
};

// Throws Error(kBadInput) when the folder of `path` does not exist or is not writable.
void CheckOutputPathWritable(const std::filesystem::path& path, const std::string& option_name);

}  // namespace lasersnap
