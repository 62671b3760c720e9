#pragma once
// The compact tree file (.tree, binary) and its text twin (.tree.json).
//
// .tree layout, little-endian:
//   header   magic "\x89TKT\r\n\x1a\n" (8) · version u32 · section count u32 ·
//            payload bytes u64 · CRC-32 of the payload u32 · reserved u32      (32 bytes)
//   payload  sections, each: tag (4 ASCII) · flags u32 · size u64 · data (size bytes)
// Sections: META (JSON object: style and free-form metadata), BRCH (24 bytes a branch),
// CV32 (16 bytes a CV: x y z r as float32) or CV16 (quantised: bounds, then 8 bytes a CV),
// LEAF (28 bytes a leaf) or LF16 (quantised: 16 bytes a leaf), and in full-float files SUMM
// (compute_stats of the tree: counts per level, lengths, bounds, sizes; tree_io.cpp has its
// layout). Readers skip sections whose tag they do not know, unless the section's flags mark
// it as required.

#include <cstddef>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "treekit/tree/tree.h"
#include "treekit/tree/tree_stats.h"

namespace treekit {

inline constexpr std::uint32_t kTreeFileVersion = 1;

struct TreeWriteOptions {
  // Store positions and radii as 16-bit integers over the tree's bounds (8 bytes a CV
  // instead of 16) and leaves in 16 bytes instead of 28. Children are re-attached exactly
  // to their parents on reading.
  bool quantize = false;
};

enum class TreeFileKind { Binary, Json };
// By extension: ".tree.json" or ".json" is Json, anything else Binary.
TreeFileKind tree_file_kind(const std::filesystem::path& path);

std::vector<std::byte> encode_tree(const Tree& tree, const TreeWriteOptions& options = {});
// encode_tree(tree, options).size() without encoding; throws what encode_tree throws.
std::size_t encoded_tree_size(const Tree& tree, const TreeWriteOptions& options = {});
// `source` names the data in error messages (usually the file name).
Tree decode_tree(std::span<const std::byte> bytes, std::string_view source = "<memory>");

std::string tree_to_json(const Tree& tree);
Tree tree_from_json(std::string_view text, std::string_view source = "<memory>");

// Reads either kind and validates it; throws FileError or InvalidTree naming the file.
Tree read_tree(const std::filesystem::path& path);

// The style and figures a .tree file carries in its SUMM section, read without decoding the
// tree (the header, the checksum over the whole payload, META and SUMM): what `treekit info`
// prints; its one stem's figures (TreeStats::stems) are the whole tree's, with the root's id
// and first CV read from BRCH and CV32. std::nullopt for a file without one (quantised or
// older files, .tree.json), for a tree with several stems (SUMM holds no figures per stem)
// or anything unusual in the header; read_tree and compute_stats then. Throws FileError for a
// file that is not a .tree or whose checksum does not match.
struct TreeSummary {
  TreeStyle style;
  TreeStats stats;
};
std::optional<TreeSummary> read_tree_summary(const std::filesystem::path& path);
// Validates, then writes atomically (temporary file + rename).
void write_tree(const Tree& tree, const std::filesystem::path& path, const TreeWriteOptions& options = {});

}  // namespace treekit
