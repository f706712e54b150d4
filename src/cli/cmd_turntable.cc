// Placeholder: replaced when issue 7 lands.
#include "commands.h"
#include "lasersnap/core/error.h"

namespace lasersnap::cli {
int RunTurntable(int, char**) { throw Error(ExitCode::kOther, "this subcommand is not built yet (issue 7)"); }
}  // namespace lasersnap::cli
