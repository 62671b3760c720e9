#pragma once
// The skin file (.skin): a bound mesh and its curve-parameter influences, tied to its rest
// tree by skin_tree_checksum, so `deform` needs only the .skin and the .tree.
//
// Layout, little-endian:
//   header   magic "\x89TKS\r\n\x1a\n" (8) · version u32 · flags u32 (1: normals, 2: UVs,
//            4: corner UVs) · tree checksum u32 · branch count u32 · vertex count u32 ·
//            triangle count u32 · influence count u32 · reserved u32 · payload bytes u64 ·
//            CRC-32 of payload u32 · reserved u32                                (56 bytes)
//   payload  positions (12 B a vertex) · normals (12 B, flag 1) · UVs (8 B, flag 2) ·
//            triangles (3 × u32) · corner UVs (3 × 2 × f32 a triangle, flag 4) ·
//            influences per vertex (u8, 1..4) ·
//            influences (branch u32 · u f32 · offset 3 × f32 · weight f32; 24 B each)
// Every count is checked against the payload size before anything is allocated, so a
// hostile header cannot ask for more memory than the file holds.
// Corner UVs (Mesh::corner_uvs: a hero's bark charts, seams by corner) came with flag 4 and
// no new version: a file without the flag is laid out, and reads, as before.

#include <cstddef>
#include <filesystem>
#include <span>
#include <string_view>
#include <vector>

#include "treekit/skin/skin_bind.h"

namespace treekit {

inline constexpr std::uint32_t kSkinFileVersion = 1;

std::vector<std::byte> encode_skin(const SkinBinding& skin);
// Throws FileError "<source>: <problem>" for anything it cannot trust (magic, version,
// checksum, counts, indices, weights).
SkinBinding decode_skin(std::span<const std::byte> bytes, std::string_view source = "<memory>");

SkinBinding read_skin(const std::filesystem::path& path);
// Atomic: temporary file, then rename.
void write_skin(const SkinBinding& skin, const std::filesystem::path& path);

}  // namespace treekit
