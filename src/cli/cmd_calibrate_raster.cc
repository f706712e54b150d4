// Placeholder: replaced when issue 4 lands.
#include "commands.h"
#include "lasersnap/core/error.h"

namespace lasersnap::cli {
int RunCalibrateRaster(int, char**) { throw Error(ExitCode::kOther, "this subcommand is not built yet (issue 4)"); }
}  // namespace lasersnap::cli
