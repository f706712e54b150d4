// lasersnap: the Qt-free command line tool (SPEC section 4).
#include <cstdio>
#include <cstring>
#include <string>

#include <opencv2/core.hpp>

#include "commands.h"
#include "lasersnap/core/error.h"
#include "lasersnap/core/memory.h"
#include "lasersnap/version.h"

namespace {

void PrintUsage(FILE* out) {
  std::fprintf(out, "usage: lasersnap SUBCOMMAND [options]   (lasersnap SUBCOMMAND --help)\n\n");
  std::fprintf(out, "LaserSnap %s: laser-stripe photos to textured 3D meshes.\n\nsubcommands:\n",
               LASERSNAP_VERSION_STRING);
  for (const auto& c : lasersnap::cli::kCommands) std::fprintf(out, "  %-22s %s\n", c.name, c.summary);
  std::fprintf(out, "\nexit codes: 0 success, 2 usage error, 3 bad input, 4 nothing to reconstruct, "
                    "1 anything else\n");
}

void PrintError(const std::string& message) {
  // One line: fold any newline a library put into its message.
  std::string line = message;
  for (char& ch : line) {
    if (ch == '\n' || ch == '\r') ch = ' ';
  }
  std::fprintf(stderr, "lasersnap: error: %s\n", line.c_str());
}

}  // namespace

int main(int argc, char** argv) {
  using lasersnap::ExitCode;
  lasersnap::RetainFreedMemory();
  if (argc < 2) {
    PrintUsage(stderr);
    return static_cast<int>(ExitCode::kUsage);
  }
  const std::string sub = argv[1];
  if (sub == "--help" || sub == "-h" || sub == "help") {
    PrintUsage(stdout);
    return 0;
  }
  if (sub == "--version") {
    std::printf("lasersnap %s\n", LASERSNAP_VERSION_STRING);
    return 0;
  }
  cv::setNumThreads(-1);
  for (const auto& c : lasersnap::cli::kCommands) {
    if (sub != c.name) continue;
    try {
      return c.run(argc - 2, argv + 2);
    } catch (const lasersnap::Error& e) {
      PrintError(e.what());
      return static_cast<int>(e.code());
    } catch (const lasersnap::Cancelled& e) {
      PrintError(e.what());
      return static_cast<int>(ExitCode::kOther);
    } catch (const cv::Exception& e) {
      PrintError(std::string("OpenCV: ") + e.err + " (" + e.func + ")");
      return static_cast<int>(ExitCode::kOther);
    } catch (const std::exception& e) {
      PrintError(e.what());
      return static_cast<int>(ExitCode::kOther);
    }
  }
  PrintError("unknown subcommand '" + sub + "'; run 'lasersnap --help' for the list");
  return static_cast<int>(ExitCode::kUsage);
}
