// Levels of detail: triangles fall and errors grow level by level, budgets hold, the error
// is the measured distance, the impostor's silhouette is the tree's, and the GLB carries
// MSFT_lod over the right meshes, passes the glTF validator and is the same bytes twice.

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>
#include <tiny_gltf.h>
#include <unistd.h>

#include "glb_model.h"
#include "test_trees.h"
#include "treekit/mesh/lod_glb.h"
#include "treekit/render/lod.h"
#include "treekit/render/render.h"
#include "treekit/render/tree_scene.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/file_util.h"

namespace treekit {
namespace {

namespace fs = std::filesystem;

LodOptions small_options() {
  LodOptions o;
  o.impostor_tile = 64;
  o.impostor_samples = 2;
  return o;
}

const LodChain& test_chain() {
  static const LodChain chain = make_lod_chain(testing::make_test_tree(8, 4), small_options());
  return chain;
}

TEST(Lod, TrianglesHalveAndErrorsGrowLevelByLevel) {
  const LodChain& chain = test_chain();
  ASSERT_EQ(chain.levels.size(), 4u);
  ASSERT_EQ(chain.scene.levels.size(), 4u);
  EXPECT_EQ(chain.levels[0].kind, LodKind::Tubes);
  EXPECT_EQ(chain.levels[1].kind, LodKind::Reduced);
  EXPECT_EQ(chain.levels[3].kind, LodKind::Impostor);
  EXPECT_EQ(chain.levels[0].error, 0.0);
  for (std::size_t i = 0; i < chain.levels.size(); ++i) {
    const LodLevelReport& r = chain.levels[i];
    const LodLevelMesh& m = chain.scene.levels[i];
    EXPECT_EQ(r.bark_triangles, m.bark.triangles.size()) << i;
    EXPECT_EQ(r.leaf_triangles, m.leaves.triangles.size()) << i;
    EXPECT_EQ(r.card_triangles, m.cards.triangles.size()) << i;
    if (i == 0) continue;
    const LodLevelReport& previous = chain.levels[i - 1];
    EXPECT_LE(r.triangles(), previous.triangles() / 2) << i;
    EXPECT_GE(r.error, previous.error) << i;
    EXPECT_GT(r.error, 0.0) << i;
    if (r.kind == LodKind::Reduced) {
      EXPECT_GT(r.tolerance, previous.tolerance) << i;
      EXPECT_EQ(r.leaf_triangles, 2 * r.leaf_cards) << i;
      EXPECT_LE(r.triangles(), r.budget) << i;
    }
  }
  EXPECT_EQ(chain.levels.back().triangles(), 4u);  // two crossed quads
  for (std::size_t i = 1; i < chain.scene.levels.size(); ++i)
    EXPECT_LE(chain.scene.levels[i].screen_coverage, chain.scene.levels[i - 1].screen_coverage);
  EXPECT_EQ(chain.scene.levels.back().screen_coverage, 0.0f);
}

TEST(Lod, EachReducedLevelKeepsItsBudget) {
  const Tree tree = testing::make_test_tree(8, 4);
  const std::size_t lod0 = test_chain().levels[0].triangles();
  LodOptions o = small_options();
  o.levels = 5;
  o.triangle_budgets = {lod0 * 3 / 4, lod0 / 5, lod0 / 10};
  const LodChain chain = make_lod_chain(tree, o);
  ASSERT_EQ(chain.levels.size(), 5u);
  for (std::size_t i = 1; i <= 3; ++i) {
    EXPECT_LE(chain.levels[i].triangles(), o.triangle_budgets[i - 1]) << i;
    EXPECT_EQ(chain.levels[i].budget, o.triangle_budgets[i - 1]) << i;
    EXPECT_LT(chain.levels[i].triangles(), chain.levels[i - 1].triangles()) << i;
  }
}

TEST(Lod, ScreenCoverageIsWhereTheNextLevelsErrorIsOnePixel) {
  const LodChain& chain = test_chain();
  Box3 box;
  for (const glm::vec3& p : chain.scene.levels[0].bark.positions) box.extend(p);
  for (const glm::vec3& p : chain.scene.levels[0].leaves.positions) box.extend(p);
  const float extent = std::max({box.size().x, box.size().y, box.size().z});
  const LodOptions defaults;
  for (std::size_t i = 0; i + 1 < chain.levels.size(); ++i) {
    const double expected = std::min(1.0, extent / (chain.levels[i + 1].error * defaults.screen_height));
    EXPECT_NEAR(chain.scene.levels[i].screen_coverage,
                std::min(expected, i ? double(chain.scene.levels[i - 1].screen_coverage) : 1.0), 1e-4)
        << i;
  }
  // A screen twice as high resolves twice the detail: each hint below 1 halves.
  LodOptions o = small_options();
  o.screen_height = 2 * defaults.screen_height;
  const LodChain fine = make_lod_chain(testing::make_test_tree(8, 4), o);
  for (std::size_t i = 0; i + 1 < chain.levels.size(); ++i)
    if (chain.scene.levels[i].screen_coverage < 1.0f) {
      EXPECT_NEAR(fine.scene.levels[i].screen_coverage, 0.5f * chain.scene.levels[i].screen_coverage, 1e-5f) << i;
    }
}

TEST(Lod, LargestDistanceIsThePointToTriangleDistance) {
  Mesh triangle;
  triangle.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  triangle.triangles = {{0, 1, 2}};
  EXPECT_NEAR(largest_distance({{0.2f, 0.2f, 0.5f}}, triangle), 0.5, 1e-6);          // over the face
  EXPECT_NEAR(largest_distance({{-3.0f, -4.0f, 0.0f}}, triangle), 5.0, 1e-5);        // nearest a corner
  EXPECT_NEAR(largest_distance({{0.5f, -2.0f, 0.0f}}, triangle), 2.0, 1e-6);         // nearest an edge
  EXPECT_NEAR(largest_distance({{0.1f, 0.1f, 0.0f}, {1.0f, 1.0f, 0.0f}}, triangle),  // the larger
              std::sqrt(0.5), 1e-6);
  EXPECT_EQ(largest_distance({}, triangle), 0.0);
}

TEST(Lod, ALevelWithoutABranchIsAtLeastThatBranchsReachAway) {
  // LOD 1 of a tree asked for very few triangles drops the twigs: its error is at least the
  // distance from a dropped twig's tip to everything the level kept.
  const Tree tree = testing::make_test_tree(8, 4);
  LodOptions o = small_options();
  o.levels = 3;
  o.triangle_budgets = {test_chain().levels[0].bark_triangles / 20 + 2 * tree.leaves.size()};
  const LodChain chain = make_lod_chain(tree, o);
  const LodLevelReport& r = chain.levels[1];
  ASSERT_LT(r.branches, chain.levels[0].branches);
  Mesh kept;
  for (const Mesh* m : {&chain.scene.levels[1].bark, &chain.scene.levels[1].leaves}) {
    const auto base = static_cast<std::uint32_t>(kept.positions.size());
    kept.positions.insert(kept.positions.end(), m->positions.begin(), m->positions.end());
    for (const glm::uvec3& t : m->triangles) kept.triangles.push_back(t + glm::uvec3(base));
  }
  EXPECT_GE(r.error + 1e-6, largest_distance(chain.scene.levels[0].bark.positions, kept));
}

// Pixels whose alpha is at least half.
std::vector<char> mask(const Image& image, int x0, int y0, int w, int h) {
  std::vector<char> m(std::size_t(w) * std::size_t(h));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      m[std::size_t(y) * std::size_t(w) + std::size_t(x)] = image.at(x0 + x, y0 + y)[3] >= 128;
  return m;
}

double iou(const std::vector<char>& a, const std::vector<char>& b) {
  std::size_t both = 0, either = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    both += a[i] && b[i];
    either += a[i] || b[i];
  }
  return either ? double(both) / double(either) : 1.0;
}

TEST(Lod, ImpostorSilhouetteMatchesARenderOfTheFullTreeAtEveryView) {
  const Tree tree = testing::make_test_tree(8, 4);
  LodOptions o = small_options();
  o.impostor_tile = 256;
  o.impostor_samples = 4;
  const LodChain chain = make_lod_chain(tree, o);
  const ImpostorAtlas& atlas = chain.atlas;
  ASSERT_EQ(atlas.cameras.size(), std::size_t(o.impostor_views));
  EXPECT_EQ(atlas.color.width, atlas.columns * atlas.tile);
  EXPECT_EQ(atlas.color.height, atlas.rows * atlas.tile);
  // The full tree as `treekit render` draws it: instanced leaves, its own sampling.
  TreeSceneOptions scene_options;
  scene_options.tubes.tolerance = o.tolerance;
  const RayScene scene(tree_scene(tree, scene_options));
  RenderOptions ro;
  ro.width = ro.height = atlas.tile;
  ro.samples = 16;
  ro.seed = 11;
  ro.transparent_background = true;
  ro.ground = false;
  double worst = 1.0;
  for (int view = 0; view < o.impostor_views; ++view) {
    const Image reference = render(scene, atlas.cameras[std::size_t(view)], ro);
    const int x0 = (view % atlas.columns) * atlas.tile, y0 = (view / atlas.columns) * atlas.tile;
    const std::vector<char> tile = mask(atlas.color, x0, y0, atlas.tile, atlas.tile);
    const std::vector<char> full = mask(reference, 0, 0, atlas.tile, atlas.tile);
    EXPECT_GT(std::count(full.begin(), full.end(), 1), 200) << view;
    const double value = iou(tile, full);
    EXPECT_GE(value, 0.9) << "view " << view;
    worst = std::min(worst, value);
    // The normal and depth tiles cover the same pixels.
    EXPECT_GE(iou(mask(atlas.normal, x0, y0, atlas.tile, atlas.tile), full), 0.9) << view;
    EXPECT_GE(iou(mask(atlas.depth, x0, y0, atlas.tile, atlas.tile), full), 0.9) << view;
  }
  RecordProperty("worst_iou", std::to_string(worst));
  // Views differ: the tile of view 0 is not the silhouette of a quarter turn.
  const Image quarter = render(scene, atlas.cameras[std::size_t(o.impostor_views / 4)], ro);
  EXPECT_LT(iou(mask(atlas.color, 0, 0, atlas.tile, atlas.tile), mask(quarter, 0, 0, atlas.tile, atlas.tile)), worst);
}

TEST(Lod, CardsStandInTheViewPlanesAndShowTheirTiles) {
  const LodChain& chain = test_chain();
  const LodLevelMesh& impostor = chain.scene.levels.back();
  ASSERT_EQ(impostor.cards.positions.size(), 8u);
  ASSERT_EQ(impostor.card_tangents.size(), 8u);
  const ImpostorAtlas& atlas = chain.atlas;
  // Views 0 and a quarter turn (rounded), as the cards are made.
  const int views[2] = {0, std::max(1, (int(atlas.cameras.size()) + 2) / 4)};
  for (int card = 0; card < 2; ++card) {
    const Camera& camera = atlas.cameras[std::size_t(views[card])];
    const glm::vec3 forward = glm::normalize(camera.target - camera.position);
    for (int c = 0; c < 4; ++c) {
      const std::size_t v = std::size_t(4 * card + c);
      // In the plane through the framed target, across the view, facing the camera.
      EXPECT_NEAR(glm::dot(impostor.cards.positions[v] - camera.target, forward), 0.0f, 1e-4f);
      EXPECT_NEAR(glm::dot(impostor.cards.normals[v], forward), -1.0f, 1e-5f);
      // UVs inside the view's tile (v up from the atlas' bottom row).
      const float u = impostor.cards.uvs[v].x, w = impostor.cards.uvs[v].y;
      const int column = views[card] % atlas.columns, row = views[card] / atlas.columns;
      EXPECT_NEAR(std::min(std::abs(u - float(column) / float(atlas.columns)),
                           std::abs(u - float(column + 1) / float(atlas.columns))),
                  0.0f, 1e-6f);
      EXPECT_NEAR(std::min(std::abs(w - (1.0f - float(row) / float(atlas.rows))),
                           std::abs(w - (1.0f - float(row + 1) / float(atlas.rows)))),
                  0.0f, 1e-6f);
    }
    // The card spans the view's frame: ortho_height a side.
    EXPECT_NEAR(glm::length(impostor.cards.positions[std::size_t(4 * card + 1)] -
                            impostor.cards.positions[std::size_t(4 * card)]),
                camera.ortho_height, 1e-4f);
  }
}

tinygltf::Model load(const std::vector<std::byte>& bytes) { return testing::load_glb(bytes); }

std::size_t mesh_triangles(const tinygltf::Model& model, int mesh) {
  std::size_t n = 0;
  for (const tinygltf::Primitive& p : model.meshes[std::size_t(mesh)].primitives)
    n += model.accessors[std::size_t(p.indices)].count / 3;
  return n;
}

TEST(Lod, GlbNamesTheLevelsInMsftLodAndHoldsTheirTriangles) {
  const LodChain& chain = test_chain();
  const tinygltf::Model model = load(encode_lod_glb(chain.scene));
  ASSERT_EQ(model.scenes.size(), chain.levels.size());
  ASSERT_EQ(model.scenes[0].nodes.size(), 1u);
  const tinygltf::Node& first = model.nodes[std::size_t(model.scenes[0].nodes[0])];
  EXPECT_EQ(mesh_triangles(model, first.mesh), chain.levels[0].triangles());
  ASSERT_TRUE(first.extensions.count("MSFT_lod"));
  const tinygltf::Value& ids = first.extensions.at("MSFT_lod").Get("ids");
  ASSERT_TRUE(ids.IsArray());
  ASSERT_EQ(ids.ArrayLen(), chain.levels.size() - 1);
  for (std::size_t i = 1; i < chain.levels.size(); ++i) {
    const tinygltf::Node& node = model.nodes[std::size_t(ids.Get(int(i - 1)).GetNumberAsInt())];
    EXPECT_EQ(mesh_triangles(model, node.mesh), chain.levels[i].triangles()) << i;
    EXPECT_EQ(node.name, "LOD " + std::to_string(i));
    // Each level is also a scene of its own.
    EXPECT_EQ(model.scenes[i].nodes.at(0), ids.Get(int(i - 1)).GetNumberAsInt());
  }
  const tinygltf::Value& coverage = first.extras.Get("MSFT_screencoverage");
  ASSERT_TRUE(coverage.IsArray());
  ASSERT_EQ(coverage.ArrayLen(), chain.levels.size());
  for (std::size_t i = 0; i < chain.levels.size(); ++i)
    EXPECT_NEAR(coverage.Get(int(i)).GetNumberAsDouble(), chain.scene.levels[i].screen_coverage, 1e-6);
  EXPECT_NE(std::find(model.extensionsUsed.begin(), model.extensionsUsed.end(), "MSFT_lod"),
            model.extensionsUsed.end());
  EXPECT_TRUE(model.extensionsRequired.empty());
  // The impostor's material: the colour and normal atlases, alpha-masked.
  ASSERT_EQ(model.images.size(), 2u);
  const tinygltf::Material& card = model.materials.back();
  EXPECT_EQ(card.alphaMode, "MASK");
  EXPECT_GE(card.pbrMetallicRoughness.baseColorTexture.index, 0);
  EXPECT_GE(card.normalTexture.index, 0);

  // One level alone: a plain GLB with that level's triangles and no extension.
  const tinygltf::Model one = load(encode_lod_glb(lod_level_scene(chain.scene, 1)));
  EXPECT_TRUE(one.extensionsUsed.empty());
  ASSERT_EQ(one.nodes.size(), 1u);
  EXPECT_EQ(mesh_triangles(one, one.nodes[0].mesh), chain.levels[1].triangles());
  EXPECT_TRUE(one.images.empty());
}

TEST(Lod, SameTreeSameBytes) {
  const LodChain again = make_lod_chain(testing::make_test_tree(8, 4), small_options());
  EXPECT_EQ(encode_lod_glb(again.scene), encode_lod_glb(test_chain().scene));
  EXPECT_EQ(again.atlas.color, test_chain().atlas.color);
  EXPECT_EQ(again.atlas.depth, test_chain().atlas.depth);
}

TEST(Lod, BadOptionsAreRefusedByName) {
  const Tree tree = testing::make_test_tree(2, 1);
  const auto refused = [&](LodOptions o, const std::string& name) {
    try {
      make_lod_chain(tree, o);
      ADD_FAILURE() << name << " accepted";
    } catch (const InvalidParameter& e) {
      EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
    }
  };
  LodOptions o = small_options();
  o.levels = 1;
  refused(o, "--levels");
  o = small_options();
  o.triangle_budgets = {100};
  refused(o, "--triangles");
  o.triangle_budgets = {100, 0};
  refused(o, "--triangles");
  o = small_options();
  o.impostor_views = 1;
  refused(o, "--impostor-views");
  o = small_options();
  o.tolerance = -1.0f;
  refused(o, "--tolerance");
}

// The validator's report on `bytes` as a GLB; empty when it cannot run here.
std::string validate(const std::vector<std::byte>& bytes, const std::string& name) {
  const std::string node = TREEKIT_NODE;
  const fs::path dir = TREEKIT_GLTF_VALIDATOR_DIR;
  const auto found = [](const std::string& p) { return !p.empty() && p.find("NOTFOUND") == std::string::npos; };
  const auto run = [](const std::string& command, int& status) {
    std::string out;
    FILE* pipe = ::popen(command.c_str(), "r");
    if (!pipe) return out;
    char buf[4096];
    while (std::size_t n = std::fread(buf, 1, sizeof buf, pipe)) out.append(buf, n);
    const int rc = ::pclose(pipe);
    status = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
    return out;
  };
  // The mesh tests install the validator (npm reads its cache in the home folder, which
  // the traced run of this suite must not): here it is used only when already there.
  if (!found(node) || !fs::exists(dir / "node_modules" / "gltf-validator")) return {};
  int status = 0;
  const fs::path file = fs::temp_directory_path() / ("treekit_lod_" + name + std::to_string(::getpid()) + ".glb");
  write_file_atomically(file, bytes);
  const std::string report =
      run("'" + node + "' '" + (dir / "validate.js").string() + "' '" + file.string() + "' 2>&1", status);
  fs::remove(file);
  EXPECT_EQ(status, 0) << report;
  return report;
}

TEST(Lod, EveryGlbPassesTheValidatorWithoutWarnings) {
  const LodChain& chain = test_chain();
  const std::string report = validate(encode_lod_glb(chain.scene), "chain");
  if (report.empty()) GTEST_SKIP() << "node, npm or gltf-validator not available";
  EXPECT_NE(report.find("\"errors\": 0"), std::string::npos) << report;
  EXPECT_NE(report.find("\"warnings\": 0"), std::string::npos) << report;
  // The only note: MSFT_lod, which the validator does not know.
  EXPECT_NE(report.find("\"infos\": 1"), std::string::npos) << report;
  EXPECT_NE(report.find("MSFT_lod"), std::string::npos) << report;
  for (std::size_t i = 0; i < chain.scene.levels.size(); ++i) {
    const std::string one = validate(encode_lod_glb(lod_level_scene(chain.scene, i)), "level" + std::to_string(i));
    EXPECT_NE(one.find("\"errors\": 0"), std::string::npos) << i << one;
    EXPECT_NE(one.find("\"warnings\": 0"), std::string::npos) << i << one;
    EXPECT_NE(one.find("\"infos\": 0"), std::string::npos) << i << one;
  }
}

}  // namespace
}  // namespace treekit
