// Rig and camera files (SPEC section 3), YAML written and read by cv::FileStorage.
#pragma once

#include <filesystem>
#include <string>

#include "lasersnap/core/rig.h"

namespace lasersnap {

// Reads and validates a rig or camera file. Throws Error(kBadInput) with a one-line message
// naming the file and the key at fault (missing key, wrong shape, wrong type, NaN, unsorted
// angles, empty file, garbage). The text read is kept in rig.source_yaml.
Rig ReadRigFile(const std::filesystem::path& path);

// Same, from text in memory; `what` names the source in messages (fuzz target entry point).
Rig ParseRigYaml(const std::string& yaml_text, const std::string& what);

// Serializes the rig (SPEC section 3 keys), then every unknown top-level key of
// rig.source_yaml, unchanged.
std::string RigToYaml(const Rig& rig);

// Validates, then writes atomically (temporary + rename).
void WriteRigFile(const Rig& rig, const std::filesystem::path& path);

}  // namespace lasersnap
