#pragma once
// Scattering trees over an area into a forest (forest.h): blue-noise positions at a
// requested density, a weighted choice of tree per instance, a random heading and an
// optional scale jitter, and bundled or file species grown in several variants.
//
// Positions come from dart throwing on a grid (random sequential adsorption): candidates
// are drawn uniformly over the area, thinned by the density map, and kept when no kept
// tree lies closer than the minimum spacing, until the requested count is reached. So every
// pair is at least the spacing apart and, below saturation, the count is exact; a count the
// spacing cannot fit stops after a bounded number of tries and the result says how many fit.
// Everything is drawn from one seeded generator of our own (not <random>'s distributions,
// whose output differs between standard libraries), on one thread: the same inputs and seed
// give the same forest, byte for byte, on any machine and thread count.
//
// Units: metres on the ground plane z = 0 (Z up), density in trees per hectare (10,000 m²).

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <glm/vec2.hpp>

#include "treekit/tree/forest.h"
#include "treekit/tree/progress.h"

namespace treekit {

// Where trees may stand: the polygon when it has points, else the rectangle [min, max].
struct ScatterArea {
  glm::dvec2 min{0.0, 0.0};
  glm::dvec2 max{0.0, 0.0};
  // A simple polygon (no edge crosses another), its points in either winding, the last
  // joined to the first; at least 3 points and at most kMaxPolygonPoints.
  std::vector<glm::dvec2> polygon;
};
inline constexpr std::size_t kMaxPolygonPoints = 10'000;

// A grey image laid over the area's bounding box as seen from above, +X right and +Y up:
// row 0 is the edge at max y, column 0 the edge at min x. The value of the pixel under a
// point (nearest pixel, no interpolation, so a black region stays empty up to its edge)
// multiplies the density there: 0 grows no tree, 1 the full density.
struct DensityMap {
  std::uint32_t width = 0;
  std::uint32_t height = 0;
  std::vector<float> values;  // width * height, row by row, each in [0, 1]
};
inline constexpr std::uint32_t kMaxDensityMapSide = 16'384;

// Netpbm greymap: binary (P5, 8- or 16-bit big-endian) or ASCII (P2), maxval 1..65535,
// comments (#) in the header; value = sample / maxval. Throws FileError naming the source,
// the field (magic, width, height, maxval, pixel N) and the problem.
DensityMap density_map_from_pgm(std::string_view bytes, std::string_view source = "<memory>");
DensityMap read_density_map(const std::filesystem::path& path);
// Binary PGM (P5) with maxval 255, each value rounded to the nearest 1/255.
std::string density_map_to_pgm(const DensityMap& map);

struct ForestScatterOptions {
  double density_per_hectare = 100.0;  // where the density map is white (or without one)
  // Metres between any two trunks. Unset: 0.67 / sqrt(density per m²), about 2/3 of the mean
  // spacing, which keeps the dart throwing well below saturation. 0: no minimum (white noise).
  std::optional<double> min_spacing;
  std::uint64_t seed = 1;
  bool random_heading = true;  // a heading uniform in [0, 360) degrees about +Z per instance
  double scale_jitter = 0.0;   // each instance's scale uniform in [1 - j, 1 + j], j in [0, 0.9]
  const DensityMap* density_map = nullptr;
  // A larger forest is refused up front: its file would pass the forest reader's 64 MB
  // (about 220 bytes an instance).
  std::size_t max_instances = 200'000;
  const Progress* progress = nullptr;  // cancellation only: the scatter takes well under a second
};

struct ScatteredTree {
  glm::dvec2 position{0.0};  // on a 1/128 m grid: floats, as the forest file stores them, exactly
  float heading_degrees = 0.0f;
  float scale = 1.0f;
  std::uint32_t source = 0;  // index into the weights
};

struct ScatterResult {
  std::vector<ScatteredTree> trees;
  double area_m2 = 0.0;       // of the polygon or rectangle
  double expected = 0.0;      // density × the integral of the map over the area
  std::size_t requested = 0;  // expected, rounded
  double min_spacing = 0.0;   // the spacing used (given or default)
  double min_distance = 0.0;  // between the closest pair, measured; +inf below two trees
  double achieved_density_per_hectare() const { return area_m2 > 0 ? double(trees.size()) / area_m2 * 1e4 : 0.0; }
};

// Throws InvalidParameter naming the field for NaN or infinite values, a rectangle without
// area, a polygon of fewer than 3 points or one that crosses itself, a density <= 0 or more
// than a given spacing allows (1 per m² unless a spacing is given), a negative spacing, an area too small
// for one tree, more than max_instances trees, a jitter outside [0, 0.9], weights that are
// not positive, or a density map without pixels. `weights` (one per source, > 0) choose each
// tree's source.
ScatterResult scatter_trees(const ScatterArea& area, std::span<const double> weights,
                            const ForestScatterOptions& options = {});

// The smallest distance between two of the points (+inf below two), exact, in about
// linear time (a grid with fewer cells than points holds two in one cell).
double min_pair_distance(std::span<const glm::dvec2> points);

// What a forest scatters: a tree file, or a species (a bundled preset's name or a .json /
// Arbaro .xml parameter file) grown in variants.
struct ForestInput {
  std::filesystem::path tree;  // a tree file (relative to the working folder, or absolute)
  std::string species;         // or a species
  double weight = 1.0;         // share of the instances, relative to the other inputs
};

// One tree file the forest names: an input's file, or a variant grown from a species.
struct ForestSource {
  std::size_t input = 0;            // index into the inputs
  std::filesystem::path file;       // where the tree is read (an input) or written (a variant)
  std::filesystem::path reference;  // as the forest file names it: relative to its folder (absolute if given so)
  std::uint64_t seed = 0;           // a variant's growth seed (1..variants)
  double weight = 1.0;              // the input's weight shared among its variants
};

// "<folder>/<stem>.forest.trees/" beside "<folder>/<stem>.forest.json": where variants go.
std::filesystem::path forest_variant_folder(const std::filesystem::path& forest_path);

// Every tree file a forest of these inputs names, in input order: a tree file as itself, a
// species as `variants` files "<name>_s<k>.tree" (k = 1..variants, the trees `treekit grow
// --seed k` grows) in forest_variant_folder. A species' name is the preset's or its file's
// stem. Throws InvalidParameter for no inputs, an input that is neither or both, a weight
// that is not positive, variants outside [1, kMaxForestVariants], or two inputs with one name.
std::vector<ForestSource> forest_sources(std::span<const ForestInput> inputs, const std::filesystem::path& forest_path,
                                         std::uint32_t variants = 1);
inline constexpr std::uint32_t kMaxForestVariants = 100;

struct ForestBuildOptions {
  ForestScatterOptions scatter;
  std::uint32_t variants = 1;          // seeds per species
  int levels = -1;                     // recursion levels of grown variants; -1: the species' own
  bool leaves = true;                  // grow variants with leaves
  bool parallel = true;                // grow variants on several threads (same bytes either way)
  const Progress* progress = nullptr;  // "grow variants"; cancellation
};

struct ForestBuild {
  Forest forest;
  std::vector<ForestSource> sources;
  ScatterResult scatter;
  std::size_t grown = 0;  // variant files written
};

// Checks every input (a tree file is read and validated, a species is loaded), scatters,
// grows the variants and writes them and the forest file in one OutputGroup: every file
// appears, or none. Errors name the input (file, species) and the problem.
ForestBuild build_forest(const ScatterArea& area, std::span<const ForestInput> inputs,
                         const std::filesystem::path& forest_path, const ForestBuildOptions& options = {});

}  // namespace treekit
