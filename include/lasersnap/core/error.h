// Error type carrying the exit code of SPEC section 4.
#pragma once

#include <stdexcept>
#include <string>

namespace lasersnap {

// Exit codes of SPEC section 4. The CLI returns them; the GUI shows the message.
enum class ExitCode : int {
  kOk = 0,
  kOther = 1,
  kUsage = 2,
  kBadInput = 3,             // missing, unreadable or corrupt file, invalid rig, size mismatch
  kNothingToReconstruct = 4  // no laser lines found, top-most line not found
};

// Thrown for every user-facing failure. what() is one line that names the file or option at
// fault and says what to do.
class Error : public std::runtime_error {
 public:
  Error(ExitCode code, const std::string& message) : std::runtime_error(message), code_(code) {}
  ExitCode code() const { return code_; }

 private:
  ExitCode code_;
};

[[noreturn]] inline void ThrowBadInput(const std::string& message) {
  throw Error(ExitCode::kBadInput, message);
}
[[noreturn]] inline void ThrowNothingToReconstruct(const std::string& message) {
  throw Error(ExitCode::kNothingToReconstruct, message);
}
[[noreturn]] inline void ThrowUsage(const std::string& message) {
  throw Error(ExitCode::kUsage, message);
}

// Thrown by long jobs when their ProgressSink asks them to stop.
class Cancelled : public std::runtime_error {
 public:
  Cancelled() : std::runtime_error("cancelled by the user") {}
};

}  // namespace lasersnap
