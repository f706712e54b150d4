// Placeholder: replaced when issue 2 lands.
#include "commands.h"
#include "lasersnap/core/error.h"

namespace lasersnap::cli {
int RunSimulate(int, char**) { throw Error(ExitCode::kOther, "this subcommand is not built yet (issue 2)"); }
}  // namespace lasersnap::cli
