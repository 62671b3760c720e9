#pragma once
// Deterministic 4-D value noise with three channels: random values on an integer lattice,
// blended with the quintic fade (C2), each axis optionally periodic with a whole number of
// cells. Values lie in [-1, 1]. Used for wind gusts and turbulence (forces.h), where the
// first axis is advected with the mean wind and the last is time.

#include <array>
#include <cstdint>

#include <glm/vec3.hpp>

namespace treekit {

struct NoiseLattice {
  std::array<double, 4> cell{1.0, 1.0, 1.0, 1.0};  // size of one cell along each axis
  std::array<std::int64_t, 4> period{0, 0, 0, 0};  // cells per period, 0 for none
  std::uint64_t seed = 0;
};

// The corner values of the last few lattice cells looked up; samples that fall in one of
// them (the tips of neighbouring branches) skip the hashing. Results are the same with or
// without it.
struct NoiseCellCache {
  static constexpr int kCells = 8;
  struct Cell {
    std::array<std::int64_t, 4> cell{};
    // The corners' three channels, each as its own array: blended channel by channel, the
    // corners stay in registers (packed vec3 stores and reloads stalled the blend).
    std::array<std::array<float, 16>, 3> corners{};
  };
  std::array<Cell, kCells> cells{};
  int used = 0;  // entries filled, up to kCells
  int next = 0;  // entry replaced next (round robin)
};

glm::vec3 value_noise(const NoiseLattice& lattice, const std::array<double, 4>& point, NoiseCellCache* cache = nullptr);

}  // namespace treekit
