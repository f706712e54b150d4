// Mesh export and import (SPEC section 5): OBJ + MTL + texture, binary PLY, binary STL.
#pragma once

#include <filesystem>
#include <string>

#include "lasersnap/core/mesh.h"

namespace lasersnap {

struct MeshWriteOptions {
  bool points_only = false;       // PLY: write vertices only (turntable --points-only)
  std::string texture_extension = ".png";  // OBJ: texture image written beside the .obj
};

// Picks the format from the extension (.obj, .ply, .stl; case-insensitive). All files appear
// together or not at all; an existing file is never truncated on failure.
// Throws Error(kUsage) for an unknown extension, Error(kOther) when writing fails.
void WriteMesh(const Mesh& mesh, const std::filesystem::path& path,
               const MeshWriteOptions& options = {});

void WriteObj(const Mesh& mesh, const std::filesystem::path& path,
              const MeshWriteOptions& options = {});
void WritePly(const Mesh& mesh, const std::filesystem::path& path,
              const MeshWriteOptions& options = {});
void WriteStl(const Mesh& mesh, const std::filesystem::path& path);

// Readers for round-trip tests and for the GUI's "open mesh". Throw Error(kBadInput).
Mesh ReadObj(const std::filesystem::path& path);  // loads map_Kd texture when present
Mesh ReadPly(const std::filesystem::path& path);  // binary little endian as written above
Mesh ReadStl(const std::filesystem::path& path);  // binary; vertices are not merged
Mesh ReadMesh(const std::filesystem::path& path);

// True when `path` has a mesh extension WriteMesh understands.
bool IsMeshExtension(const std::filesystem::path& path);

}  // namespace lasersnap
