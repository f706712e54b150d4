// Placeholder: replaced when issue 3 lands.
#include "commands.h"
#include "lasersnap/core/error.h"

namespace lasersnap::cli {
int RunReconstruct(int, char**) { throw Error(ExitCode::kOther, "this subcommand is not built yet (issue 3)"); }
}  // namespace lasersnap::cli
