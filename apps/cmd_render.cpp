// treekit render: preview pictures, turntables and wind filmstrips of trees, meshes and
// forests, ray traced on the CPU.

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <optional>
#include <regex>
#include <string>
#include <utility>
#include <vector>

#include <unistd.h>

#include "commands.h"
#include "option_checks.h"
#include "output_guard.h"
#include "terminal.h"
#include "treekit/render/camera.h"
#include "treekit/render/image.h"
#include "treekit/render/render.h"
#include "treekit/render/render_input.h"
#include "treekit/tree/budget.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/file_util.h"
#include "treekit/tree/forces.h"
#include "treekit/tree/frame_pattern.h"
#include "treekit/tree/tree_io.h"

namespace treekit::cli {
namespace {

struct Args {
  std::string input;
  std::string output;
  std::string size = "1024x1024";
  int samples = RenderOptions{}.samples;
  std::string view = "three-quarter";
  int turntable = 0;
  std::string filmstrip;
  std::string forces;
  double time = 0.0;
  bool wireframe = false;
  float bark_checker = 0.0f;  // squares a UV unit; 0: off
  std::optional<std::uint32_t> focus_branch;
  std::string tree;  // with a mesh input: the tree it was made from (for --focus-branch)
  bool no_leaves = false;
  bool no_ground = false;
  bool full_detail = false;
  bool transparent = false;
  bool ortho = false;
  float fov = 30.0f;
  float sun_azimuth = RenderOptions{}.sun_azimuth_degrees;
  float sun_elevation = RenderOptions{}.sun_elevation_degrees;
  float exposure = 1.0f;
  float tolerance = 0.0f;
  std::uint32_t seed = 0;
  int columns = 0;
};

struct ImageSize {
  int width = 0, height = 0;
};

ImageSize parse_size(const std::string& text) {
  static const std::regex pattern(R"(^\s*(\d{1,5})\s*[xX]\s*(\d{1,5})\s*$)");
  std::smatch m;
  if (!std::regex_match(text, m, pattern))
    throw InvalidParameter("--size '" + text + "': expected WIDTHxHEIGHT, e.g. 1024x768");
  const ImageSize s{std::stoi(m[1]), std::stoi(m[2])};
  if (s.width < 1 || s.height < 1 || s.width > 16384 || s.height > 16384)
    throw InvalidParameter("--size '" + text + "': each side must be 1 .. 16384 pixels");
  // Every pixel is traced with --samples rays: past this a picture takes hours.
  constexpr std::int64_t kMaxPixels = std::int64_t{64} << 20;
  const std::int64_t pixels = std::int64_t(s.width) * s.height;
  if (pixels > kMaxPixels)
    throw InvalidParameter("--size '" + text + "': " + std::to_string(pixels) + " pixels is more than the " +
                           std::to_string(kMaxPixels) + " (64 megapixels) a render accepts");
  return s;
}

struct TimeRange {
  double t0 = 0, t1 = 0;
  int count = 0;
  double at(int i) const { return count <= 1 ? t0 : t0 + (t1 - t0) * double(i) / double(count - 1); }
};

TimeRange parse_filmstrip(const std::string& text) {
  static const std::regex pattern(R"(^\s*([-+0-9.eE]+)\s*:\s*([-+0-9.eE]+)\s*:\s*(\d{1,4})\s*$)");
  std::smatch m;
  TimeRange r;
  try {
    if (!std::regex_match(text, m, pattern)) throw std::invalid_argument("shape");
    r.t0 = std::stod(m[1]);
    r.t1 = std::stod(m[2]);
    r.count = std::stoi(m[3]);
  } catch (const std::exception&) {
    throw InvalidParameter("--filmstrip '" + text + "': expected T0:T1:N, e.g. 0:4:8 (seconds, frame count)");
  }
  if (!std::isfinite(r.t0) || !std::isfinite(r.t1) || r.count < 1 || r.count > 256)
    throw InvalidParameter("--filmstrip '" + text + "': times must be finite and N in 1 .. 256");
  return r;
}

// Where frame `index` of a turntable goes: a printf-style %d in the name (e.g. spin_%04d.png)
// takes the frame number; otherwise "_0000" is added before the extension.
std::filesystem::path frame_path(const std::filesystem::path& pattern, int index) {
  try {
    return pattern.parent_path() / numbered_frame_pattern(pattern.filename().string()).name(index);
  } catch (const InvalidParameter& e) {
    throw InvalidParameter(std::string("render: -o ") + e.what());
  }
}

// Refuse an output that cannot be written before spending minutes on the picture.
void check_writable(const std::filesystem::path& output) {
  const std::filesystem::path folder = output.parent_path().empty() ? std::filesystem::path(".") : output.parent_path();
  std::error_code ec;
  if (!std::filesystem::is_directory(folder, ec))
    throw FileError(output.string() + ": cannot write: folder '" + folder.string() + "' does not exist");
  if (::access(folder.c_str(), W_OK) != 0) throw FileError(output.string() + ": cannot write: " + std::strerror(errno));
  if (std::filesystem::is_directory(output, ec)) throw FileError(output.string() + ": is a folder");
}

// Refuse an output (the picture, or any turntable frame) that is one of the inputs.
void refuse_overwriting_inputs(const Args& a) {
  std::vector<NamedPath> inputs{{"input", a.input}, {"--forces", a.forces}, {"--tree", a.tree}};
  for (NamedPath& member : forest_members(a.input)) inputs.push_back(std::move(member));
  std::vector<NamedPath> outputs;
  if (a.turntable > 0)
    for (int i = 0; i < a.turntable; ++i)
      outputs.push_back({"-o (frame " + std::to_string(i) + ")", frame_path(a.output, i)});
  else
    outputs.push_back({"-o", a.output});
  refuse_output_over_input("render", inputs, outputs);
}

// Embree's share of a scene is refused before the BVH is built (ray_tracer_bytes in
// render_scene.h: stored triangles and instances).

RenderScene within_budget(RenderScene scene, const std::string& input) {
  const double triangles = double(triangle_count(scene));
  check_memory_budget(ray_tracer_bytes(scene), "render " + input + ": " + std::to_string(instance_count(scene)) +
                                                   " instances, " + std::to_string(std::size_t(triangles)) +
                                                   " triangles for the ray tracer");
  return scene;
}

// A Progress that forwards to the bar with the frame number in the stage name.
Progress frame_progress(const Progress* bar, int frame, int frames, const std::string& what) {
  Progress p;
  p.cancel = bar->cancel;
  p.report = [bar, frame, frames, what](std::string_view stage, double fraction) {
    const std::string label =
        frames > 1 ? what + " " + std::to_string(frame + 1) + "/" + std::to_string(frames) : std::string(stage);
    report_progress(bar, label, fraction);
  };
  return p;
}

void run(const Args& a) {
  const ImageSize size = parse_size(a.size);
  if (a.samples < 1 || a.samples > 4096)
    throw InvalidParameter("--samples " + std::to_string(a.samples) + ": must be 1 .. 4096");
  if (a.turntable < 0 || a.turntable > 3600)
    throw InvalidParameter("--turntable " + std::to_string(a.turntable) + ": must be 1 .. 3600");
  const bool filmstrip = !a.filmstrip.empty();
  if (filmstrip && a.turntable > 0) throw InvalidParameter("--filmstrip and --turntable cannot be combined");
  if (filmstrip && a.forces.empty()) throw InvalidParameter("--filmstrip needs --forces F.json (the wind to film)");
  const TimeRange times = filmstrip ? parse_filmstrip(a.filmstrip) : TimeRange{a.time, a.time, 1};
  // A filmstrip holds every frame and then the sheet; RGBA at most, PNG rows on top.
  check_memory_budget(double(size.width) * double(size.height) * 4.0 * (filmstrip ? 2.0 * times.count : 2.0),
                      "render --size " + a.size);
  const View view = parse_view(a.view);
  const std::filesystem::path output = a.output;
  refuse_overwriting_inputs(a);
  check_writable(output);

  ProgressBar bar;
  const RenderInput input = read_render_input(a.input, bar.progress());
  std::optional<ForceField> forces;
  if (!a.forces.empty()) forces = read_forces(a.forces);
  const ForceField* field = forces ? &*forces : nullptr;
  const bool mesh_input = input.kind == RenderInputKind::Mesh;
  if (!a.tree.empty() && (!mesh_input || !a.focus_branch))
    throw InvalidParameter(
        "--tree: only for --focus-branch on a mesh input (it names the tree the mesh was made from)");
  if (a.focus_branch && input.kind != RenderInputKind::Tree && !(mesh_input && !a.tree.empty()))
    throw InvalidParameter("--focus-branch needs a .tree input, or a mesh with --tree T (" + a.input +
                           " has no branches)");
  if (mesh_input && a.focus_branch && !a.forces.empty())
    throw InvalidParameter("--focus-branch on a mesh: --forces would pose the tree and not the mesh");

  const float aspect = float(size.width) / float(size.height);
  FramingOptions framing;
  framing.view = view;
  framing.projection = a.ortho ? Projection::Orthographic : Projection::Perspective;
  framing.vertical_fov_degrees = a.fov;

  // One camera for the whole shot: the junction, or the box of every pose in it.
  Camera camera;
  if (a.focus_branch) {
    JunctionFramingOptions jf;
    jf.vertical_fov_degrees = a.fov;
    camera = mesh_input ? frame_junction(read_tree(a.tree), *a.focus_branch, aspect, jf)
                        : frame_junction(input_tree(input, field, times.at(0)), *a.focus_branch, aspect, jf);
  } else {
    Box3 box;
    for (int i = 0; i < times.count; ++i) box.extend(input_bounds(input, field, times.at(i)));
    if (box.empty()) throw InvalidParameter(a.input + ": nothing to draw");
    camera = a.turntable > 0 ? frame_box(turntable_bounds(box), aspect, framing) : frame_box(box, aspect, framing);
  }

  InputSceneOptions scene_options;
  scene_options.tree.leaves = !a.no_leaves;
  scene_options.tree.continuous_bark_uvs = a.bark_checker > 0.0f;
  scene_options.tree.tubes.tolerance = a.tolerance > 0.0f ? a.tolerance : preview_tube_tolerance(camera, size.height);
  // A forest's trees get the detail their size on screen needs; a turntable moves the camera,
  // so it keeps full detail.
  if (input.kind == RenderInputKind::Forest && input.trees.forest.instances.size() > 1 && !a.full_detail &&
      a.turntable == 0) {
    scene_options.screen.camera = camera;
    scene_options.screen.image_height = size.height;
  }
  // Refused before a mesh is built: a forest of 200 black tupelos meshed for 22 s and took
  // 1.3 GB before the count after meshing refused it.
  const std::size_t estimate = estimated_triangles(input, scene_options);
  const std::size_t trees = input.kind == RenderInputKind::Mesh ? 0 : input.trees.forest.instances.size();
  check_memory_budget(estimated_ray_tracer_bytes(input, field != nullptr, scene_options),
                      "render " + a.input + ": " +
                          (trees ? std::to_string(trees) + (trees == 1 ? " tree, " : " trees, ") : std::string()) +
                          "an estimated " + std::to_string(estimate) + " triangles for the ray tracer");

  RenderOptions render_options;
  render_options.width = size.width;
  render_options.height = size.height;
  render_options.samples = a.samples;
  render_options.seed = a.seed;
  render_options.sun_azimuth_degrees = a.sun_azimuth;
  render_options.sun_elevation_degrees = a.sun_elevation;
  render_options.ground = !a.no_ground;
  render_options.transparent_background = a.transparent;
  render_options.wireframe = a.wireframe;
  render_options.bark_checker = a.bark_checker;
  render_options.exposure = a.exposure;

  if (filmstrip) {
    std::vector<Image> frames;
    for (int i = 0; i < times.count; ++i) {
      const Progress p = frame_progress(bar.progress(), i, times.count, "frame");
      scene_options.progress = &p;
      render_options.progress = &p;
      const RayScene scene(within_budget(input_scene(input, field, times.at(i), scene_options), a.input));
      frames.push_back(render(scene, camera, render_options));
    }
    ContactSheetOptions sheet;
    sheet.columns = a.columns;
    const Image image = contact_sheet(frames, sheet);
    bar.finish();
    write_png(image, output);
    std::printf("%s: %d poses t = %g .. %g s, %dx%d\n", output.string().c_str(), times.count, times.t0, times.t1,
                image.width, image.height);
    return;
  }

  scene_options.progress = bar.progress();
  const RayScene scene(within_budget(input_scene(input, field, a.time, scene_options), a.input));
  if (a.turntable > 0) {
    const glm::vec3 pivot = scene.bounds().center();
    OutputGroup frames;  // every frame or none
    for (int i = 0; i < a.turntable; ++i) {
      const Progress p = frame_progress(bar.progress(), i, a.turntable, "frame");
      render_options.progress = &p;
      const Image image = render(scene, orbit(camera, pivot, 360.0f * float(i) / float(a.turntable)), render_options);
      write_png(image, frame_path(output, i));
    }
    frames.commit();
    bar.finish();
    std::printf("%s .. %s: %d frames, %dx%d\n", frame_path(output, 0).string().c_str(),
                frame_path(output, a.turntable - 1).string().c_str(), a.turntable, size.width, size.height);
    return;
  }
  render_options.progress = bar.progress();
  const Image image = render(scene, camera, render_options);
  bar.finish();
  write_png(image, output);
  std::printf("%s: %dx%d, %zu triangles drawn (%zu stored), %zu instances\n", output.string().c_str(), size.width,
              size.height, triangle_count(scene.scene()), stored_triangle_count(scene.scene()),
              instance_count(scene.scene()));
}

}  // namespace

void add_render_command(CLI::App& app) {
  auto args = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand("render", "Ray-trace a preview picture of a tree, mesh or forest (PNG)");
  cmd->add_option("input", args->input, "A .tree/.tree.json, an .obj/.ply mesh or a .forest.json")->required();
  cmd->add_option("-o,--output", args->output, "Output PNG (turntables: a name with %04d, or _NNNN is added)")
      ->required();
  cmd->add_option("--size", args->size, "Image size WIDTHxHEIGHT (per frame for filmstrips)")->capture_default_str();
  cmd->add_option("--samples", args->samples, "Camera rays per pixel (anti-aliasing and noise)")
      ->check(integer_in(1, 4096))
      ->capture_default_str();
  cmd->add_option("--view", args->view, "front, side, top or three-quarter")->capture_default_str();
  cmd->add_option("--turntable", args->turntable, "Write N frames going once round the tree")
      ->check(integer_in(1, 3600));
  cmd->add_option("--filmstrip", args->filmstrip, "T0:T1:N: N poses of the --forces shot in one contact sheet");
  cmd->add_option("--columns", args->columns, "Filmstrip columns (default: a sheet close to 4:3)")
      ->check(integer_in(1, 256));
  cmd->add_option("--forces", args->forces, "Force-field JSON to pose the tree in");
  cmd->add_option("--time", args->time, "Time of the pose in seconds (with --forces)")
      ->check(finite_in(-1e9, 1e9))
      ->capture_default_str();
  cmd->add_flag("--wireframe", args->wireframe, "Draw triangle edges over the bark or mesh");
  cmd->add_option("--bark-checker", args->bark_checker,
                  "Shade the bark (or mesh) with a checker of N squares per texture-coordinate unit, to see its "
                  "UVs and their seams (leaves unchanged)")
      ->check(finite_in(0.0, 1e6, true));
  cmd->add_option("--focus-branch", args->focus_branch, "Close-up of the junction where branch ID leaves its parent");
  cmd->add_option("--tree", args->tree, "With a mesh input and --focus-branch: the tree the mesh was made from");
  cmd->add_flag("--no-leaves", args->no_leaves, "Leave the leaves out");
  cmd->add_flag("--no-ground", args->no_ground, "No ground plane (and no shadow on it)");
  cmd->add_flag("--full-detail", args->full_detail,
                "Forests: mesh every tree in full (by default each gets the detail its size on screen needs: "
                "coarser tubes, no branches under half a pixel, fewer and larger leaves under a pixel)");
  cmd->add_flag("--transparent", args->transparent, "RGBA with a transparent background, no ground");
  cmd->add_flag("--ortho", args->ortho, "Orthographic instead of perspective projection");
  cmd->add_option("--fov", args->fov, "Vertical field of view, degrees")
      ->check(finite_in(0.0, 179.0, true))
      ->capture_default_str();
  cmd->add_option("--sun-azimuth", args->sun_azimuth, "Sun compass angle, degrees counter-clockwise from +X")
      ->check(finite_in(-3600.0, 3600.0))
      ->capture_default_str();
  cmd->add_option("--sun-elevation", args->sun_elevation, "Sun height above the horizon, degrees")
      ->check(finite_in(-90.0, 90.0))
      ->capture_default_str();
  cmd->add_option("--exposure", args->exposure, "Brightness multiplier before tone mapping")
      ->check(finite_in(0.0, 1e6))
      ->capture_default_str();
  cmd->add_option("--tolerance", args->tolerance, "Tube meshing tolerance in metres (default: a third of a pixel)")
      ->check(finite_in(1e-4, 1e3));
  cmd->add_option("--seed", args->seed, "Sampling seed (same seed, same bytes)")
      ->check(unsigned_in(UINT32_MAX))
      ->capture_default_str();
  cmd->footer(
      "Examples:\n"
      "  treekit render tupelo.tree -o tupelo.png\n"
      "  treekit render tupelo.tree -o spin_%04d.png --turntable 36 --size 640x800\n"
      "  treekit render tupelo.tree -o gust.png --forces wind.json --filmstrip 0:3:8 --size 320x400\n"
      "  treekit render hero.obj -o fillet.png --wireframe --view side\n"
      "  treekit render hero.ply -o hero_uvs.png --bark-checker 4\n"
      "  treekit render tupelo.tree -o junction.png --focus-branch 12 --wireframe --no-leaves\n"
      "  treekit render hero.ply --tree tupelo.tree --focus-branch 12 -o hero_junction.png");
  cmd->callback([args] {
    if (args->forces.empty() && args->time != 0.0)
      throw InvalidParameter("--time needs --forces F.json (there is nothing to pose the tree in)");
    if (args->transparent) args->no_ground = true;
    run(*args);
  });
}

}  // namespace treekit::cli
