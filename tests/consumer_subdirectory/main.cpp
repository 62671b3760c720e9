// Grows a small aspen and writes its tubes as an OBJ file named on the command line.
#include <cstdio>

#include "treekit/mesh/mesh_io.h"
#include "treekit/mesh/tubes.h"
#include "treekit/tree/species_params.h"
#include "treekit/tree/weber_penn.h"

int main(int argc, char** argv) {
  if (argc != 2) return 2;
  treekit::GrowOptions grow;
  grow.levels = 2;
  grow.leaves = false;
  const treekit::Tree tree = treekit::grow_tree(treekit::bundled_species_params("quaking_aspen"), grow);
  const treekit::TubeMesh tubes = treekit::make_tubes(tree);
  treekit::write_mesh(argv[1], tubes.mesh);
  std::printf("%zu branches, %zu tube triangles\n", tree.branches.size(), tubes.mesh.triangles.size());
  return tubes.mesh.triangles.empty() ? 1 : 0;
}
