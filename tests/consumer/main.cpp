// Grows a small aspen, makes its filleted hero mesh and proves it closed and manifold.
#include <cstdio>

#include "treekit/fillet/hero_mesh.h"
#include "treekit/meshops/mesh_check.h"
#include "treekit/tree/species_params.h"
#include "treekit/tree/weber_penn.h"

int main() {
  treekit::GrowOptions grow;
  grow.levels = 2;
  grow.leaves = false;
  const treekit::Tree tree = treekit::grow_tree(treekit::bundled_species_params("quaking_aspen"), grow);
  treekit::HeroMeshOptions options;
  options.twigs = false;
  const treekit::HeroMesh hero = treekit::make_hero_mesh(tree, options);
  const treekit::MeshCheckReport report = treekit::check_mesh(hero.hero);
  std::printf("%zu branches, hero mesh of %zu triangles: %s\n", tree.branches.size(), hero.hero.triangles.size(),
              report.passed() ? "passed" : "failed");
  return report.passed() && !hero.hero.triangles.empty() ? 0 : 1;
}
