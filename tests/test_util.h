// Helpers shared by tests: run the lasersnap executable, make scratch folders.
#pragma once

#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>

namespace lasersnap::test {

struct CommandResult {
  int exit_code = -1;
  std::string out;  // stdout
  std::string err;  // stderr
};

inline std::filesystem::path LasersnapExe() {
  return std::filesystem::path(LASERSNAP_BINARY_DIR) / "lasersnap";
}

inline std::string ReadWholeFile(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// A path in single quotes for /bin/sh. Built with append, not operator+: GCC 12 reports a false
// -Wrestrict on chains of + at -O3 (bug 105329).
inline std::string ShellQuote(const std::filesystem::path& p) {
  std::string q(1, '\'');
  q.append(p.string()).push_back('\'');
  return q;
}

// Runs `lasersnap ARGS` through /bin/sh (args are pasted as given; quote paths with ShellQuote).
inline CommandResult RunLasersnap(const std::string& args) {
  namespace fs = std::filesystem;
  static int counter = 0;
  const fs::path dir = fs::temp_directory_path();
  const std::string tag = std::to_string(::getpid()) + "_" + std::to_string(counter++);
  const fs::path out = dir / ("ls_out_" + tag), err = dir / ("ls_err_" + tag);
  std::string cmd = ShellQuote(LasersnapExe());
  cmd.append(" ").append(args).append(" </dev/null >").append(ShellQuote(out)).append(" 2>").append(ShellQuote(err));
  const int status = std::system(cmd.c_str());
  CommandResult r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  r.out = ReadWholeFile(out);
  r.err = ReadWholeFile(err);
  fs::remove(out);
  fs::remove(err);
  return r;
}

// A fresh empty folder under the system temp dir, removed by the destructor.
class ScratchDir {
 public:
  explicit ScratchDir(const std::string& name) {
    std::random_device rd;
    path_ = std::filesystem::temp_directory_path() /
            ("lasersnap_" + name + "_" + std::to_string(::getpid()) + "_" + std::to_string(rd()));
    std::filesystem::create_directories(path_);
  }
  ~ScratchDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& s) const { return path_ / s; }

 private:
  std::filesystem::path path_;
};

}  // namespace lasersnap::test
