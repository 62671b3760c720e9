// The exact search of the mesh command, kept out of the light executable: it is the one part
// of meshing that needs CGAL.

#include "commands.h"
#include "treekit/meshops/tube_check.h"

namespace treekit::cli {

TubeSearch exact_tube_search() {
  return [](const Tree& tree, const TubeMesh& tubes, bool every_piece,
            const Progress* progress) -> std::optional<std::pair<std::string, std::string>> {
    const TubeCheckResult r = check_tubes(tree, tubes, {.search_every_piece = every_piece, .progress = progress});
    if (r.passed) return std::nullopt;
    return std::pair(r.piece, r.problem);
  };
}

}  // namespace treekit::cli
