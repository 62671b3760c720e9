#include "treekit/meshops/tube_check.h"

#include <cstdint>
#include <numeric>
#include <vector>

#include <tbb/parallel_for.h>

#include "treekit/mesh/tube_structure.h"
#include "triangle_predicates.h"

namespace treekit {
TubeCheckResult check_tubes(const Tree& tree, const TubeMesh& tubes, const TubeCheckOptions& options) {
  const TubeStructureResult structure = check_tube_structure(tubes, {.progress = options.progress});
  if (!structure.passed) return {false, describe_piece(tree, tubes.pieces[structure.piece]), structure.problem};

  std::vector<std::size_t> searched;
  for (std::size_t i = 0; i < tubes.pieces.size(); ++i)
    if (options.search_every_piece || tubes.pieces[i].may_touch_itself) searched.push_back(i);
  std::vector<std::size_t> crossings(searched.size(), 0);
  tbb::parallel_for(std::size_t{0}, searched.size(), [&](std::size_t k) {
    const TubePiece& p = tubes.pieces[searched[k]];
    std::vector<std::uint32_t> triangles(p.triangle_count);
    std::iota(triangles.begin(), triangles.end(), p.first_triangle);
    crossings[k] = detail::count_intersecting_pairs(tubes.mesh, triangles, 1, options.progress);
  });
  for (std::size_t k = 0; k < searched.size(); ++k)
    if (crossings[k] > 0)
      return {false, describe_piece(tree, tubes.pieces[searched[k]]), "its triangles intersect each other"};
  return {};
}

}  // namespace treekit
