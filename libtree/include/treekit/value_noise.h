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

glm::vec3 value_noise(const NoiseLattice& lattice, const std::array<double, 4>& point);

}  // namespace treekit
