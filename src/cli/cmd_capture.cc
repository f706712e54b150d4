// Placeholder: replaced when issue 6 lands.
#include "commands.h"
#include "lasersnap/core/error.h"

namespace lasersnap::cli {
int RunCapture(int, char**) { throw Error(ExitCode::kOther, "this subcommand is not built yet (issue 6)"); }
}  // namespace lasersnap::cli
