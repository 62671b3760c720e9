// GLB export of a MeshScene, streamed from the scene's arrays: the JSON chunk is composed
// from the layout, and the binary chunk is written view by view, each array converted to
// glTF's axes (and the bark split at its UV seam, render_split.h) a chunk at a time on its
// way to the file, so no copy of the mesh is built. The same model through tinygltf
// (gltf_writer.cpp) copies every array four times; tubes_bench times both.

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <span>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#include <glm/geometric.hpp>
#include <glm/gtc/quaternion.hpp>

#include "treekit/mesh/gltf_builder.h"
#include "treekit/mesh/mesh_io.h"
#include "treekit/tree/errors.h"
#include "treekit/tree/file_util.h"

#include "append_number.h"
#include "render_split.h"

namespace treekit {
namespace {

using gltf::to_y_up;

constexpr int kFloat = 5126, kUnsignedInt = 5125;
constexpr int kArrayBuffer = 34962, kElementArrayBuffer = 34963;

const glm::quat kToYUp = glm::angleAxis(-0.5f * 3.14159265358979f, glm::vec3(1, 0, 0));

using detail::append_number;

// Names are ours ("bark", "leaves"): plain ASCII, nothing to escape.
void append_string(std::string& out, const std::string& s) {
  out += '"';
  out += s;
  out += '"';
}

// Writes `count` elements of type T, element(i) each, through a small buffer.
template <class T, class Element>
void stream(const ByteSink& write, std::size_t count, Element element) {
  constexpr std::size_t kChunk = 4096;
  std::vector<T> buffer(std::min(count, kChunk));
  for (std::size_t at = 0; at < count; at += kChunk) {
    const std::size_t n = std::min(kChunk, count - at);
    for (std::size_t i = 0; i < n; ++i) buffer[i] = element(at + i);
    write(std::as_bytes(std::span(buffer.data(), n)));
  }
}

// The buffer views and accessors of one binary chunk, and the JSON that describes them.
class GlbLayout {
 public:
  using Producer = std::function<void(const ByteSink&)>;

  // A view of `bytes` bytes that `produce` writes when the file is written.
  int view(std::size_t bytes, int target, Producer produce) {
    const std::size_t offset = (size_ + 3) / 4 * 4;
    views_.push_back({bytes, offset, target, std::move(produce)});
    size_ = offset + bytes;
    return static_cast<int>(views_.size() - 1);
  }

  int accessor(int view, std::size_t count, int component, const char* type, const std::string& bounds = {}) {
    std::string& a = accessors_.emplace_back("{\"bufferView\":");
    append_number(a, static_cast<std::size_t>(view));
    a += ",\"byteOffset\":0,\"componentType\":";
    append_number(a, static_cast<std::size_t>(component));
    a += ",\"count\":";
    append_number(a, count);
    a += ",\"type\":\"";
    a += type;
    a += '"';
    a += bounds;
    a += '}';
    return static_cast<int>(accessors_.size() - 1);
  }

  std::size_t binary_size() const { return (size_ + 3) / 4 * 4; }

  void append_views_json(std::string& out) const {
    out += "\"bufferViews\":[";
    for (std::size_t i = 0; i < views_.size(); ++i) {
      out += i ? ",{\"buffer\":0,\"byteOffset\":" : "{\"buffer\":0,\"byteOffset\":";
      append_number(out, views_[i].offset);
      out += ",\"byteLength\":";
      append_number(out, views_[i].bytes);
      if (views_[i].target) {
        out += ",\"target\":";
        append_number(out, static_cast<std::size_t>(views_[i].target));
      }
      out += '}';
    }
    out += "],\"accessors\":[";
    for (std::size_t i = 0; i < accessors_.size(); ++i) {
      if (i) out += ',';
      out += accessors_[i];
    }
    out += ']';
  }

  // The binary chunk: each view, then the zero bytes that pad it to 4.
  void write_binary(const ByteSink& write) const {
    static constexpr std::array<std::byte, 4> kZeros{};
    std::size_t at = 0;
    for (const View& v : views_) {
      if (v.offset > at) write(std::span(kZeros.data(), v.offset - at));
      std::size_t written = 0;
      v.produce([&](std::span<const std::byte> bytes) {
        written += bytes.size();
        write(bytes);
      });
      if (written != v.bytes) throw std::logic_error("glb: a view wrote a size other than its own");
      at = v.offset + v.bytes;
    }
    if (binary_size() > at) write(std::span(kZeros.data(), binary_size() - at));
  }

 private:
  struct View {
    std::size_t bytes, offset;
    int target;
    Producer produce;
  };
  std::vector<View> views_;
  std::vector<std::string> accessors_;
  std::size_t size_ = 0;
};

// The bounds glTF requires on positions (in glTF's axes), as the doubles the floats are.
std::string position_bounds(const std::vector<glm::vec3>& positions, bool y_up) {
  glm::vec3 lo(std::numeric_limits<float>::max()), hi(std::numeric_limits<float>::lowest());
  for (const glm::vec3& p : positions) {
    const glm::vec3 q = y_up ? to_y_up(p) : p;
    lo = glm::min(lo, q);
    hi = glm::max(hi, q);
  }
  std::string s = ",\"max\":[";
  for (int k = 0; k < 3; ++k) {
    if (k) s += ',';
    append_number(s, double(hi[k]));
  }
  s += "],\"min\":[";
  for (int k = 0; k < 3; ++k) {
    if (k) s += ',';
    append_number(s, double(lo[k]));
  }
  return s + ']';
}

glm::vec3 unit_normal(glm::vec3 n) {
  const float len = glm::length(n);
  return len > 0.0f && std::isfinite(len) ? n / len : glm::vec3(0, 1, 0);
}

struct GlbMesh {
  std::string name;
  int material;
  std::string attributes;  // "POSITION":i,...
  int indices;
};

// A mesh as the file holds it: positions and normals in glTF's axes when `y_up`, unit
// normals, v flipped (glTF's image rows run downwards), and the render split applied, all
// on the way to the file. `mesh` and `split` are kept by the caller until it is written.
// The shader-wind attributes (wind_data.h) of `count` vertices, element(i) the element of
// vertex i, in glTF's axes: _PIVOT (pivot, parent element or -1), _AXIS (unit axis,
// length), _WIND (level, flexibility, frequency, phase) and TEXCOORD_1 (the element's texel
// in the Pivot Painter textures). Appended to `attributes` (after another attribute) or, for
// EXT_mesh_gpu_instancing, without the texel.
template <class ElementOf>
void add_wind_attributes(GlbLayout& layout, std::string& attributes, const WindVertexData& wind, std::size_t count,
                         ElementOf element, bool texel) {
  const std::vector<WindElement>& elements = wind.elements;
  const auto add = [&](const char* name, const char* type, std::size_t bytes, auto value) {
    attributes += name;
    const int view =
        layout.view(count * bytes, texel ? kArrayBuffer : 0, [&elements, element, value, count](const ByteSink& w) {
          stream<decltype(value(elements[0], 0u))>(w, count, [&](std::size_t i) {
            const std::uint32_t e = element(i);
            return value(elements[e], e);
          });
        });
    append_number(attributes, static_cast<std::size_t>(layout.accessor(view, count, kFloat, type)));
  };
  add(",\"_PIVOT\":", "VEC4", sizeof(glm::vec4),
      [](const WindElement& e, std::uint32_t) { return glm::vec4(to_y_up(e.pivot), static_cast<float>(e.parent)); });
  add(",\"_AXIS\":", "VEC4", sizeof(glm::vec4),
      [](const WindElement& e, std::uint32_t) { return glm::vec4(to_y_up(e.axis), e.length); });
  add(",\"_WIND\":", "VEC4", sizeof(glm::vec4), [](const WindElement& e, std::uint32_t) {
    return glm::vec4(static_cast<float>(e.level), e.flexibility, e.frequency, e.phase);
  });
  if (texel) {
    const glm::ivec2 size = pivot_painter_size(elements.size());
    add(",\"TEXCOORD_1\":", "VEC2", sizeof(glm::vec2),
        [size](const WindElement&, std::uint32_t e) { return pivot_painter_uv(e, size); });
  }
}

GlbMesh add_mesh(GlbLayout& layout, const std::string& name, const Mesh& mesh, const detail::RenderSplit& split,
                 bool y_up, int material, const MeshWriteOptions& options, const WindVertexData* wind = nullptr,
                 const std::vector<std::uint32_t>* vertex_elements = nullptr) {
  const std::size_t nv = mesh.positions.size(), count = nv + split.copy_source.size();
  const auto axes = [y_up](glm::vec3 v) { return y_up ? to_y_up(v) : v; };
  GlbMesh out{name, material, "\"POSITION\":", -1};
  const int positions =
      layout.view(count * sizeof(glm::vec3), kArrayBuffer, [&mesh, &split, axes, nv, count](const ByteSink& w) {
        stream<glm::vec3>(w, count,
                          [&](std::size_t i) { return axes(mesh.positions[i < nv ? i : split.copy_source[i - nv]]); });
      });
  append_number(out.attributes, static_cast<std::size_t>(layout.accessor(positions, count, kFloat, "VEC3",
                                                                         position_bounds(mesh.positions, y_up))));
  // The attribute of each output vertex, the changed ones (in vertex order) walked alongside.
  // No stored values (UVs of a mesh with corner UVs only): the unchanged vertices take zero,
  // as the split planned them.
  const auto attribute = [&split, nv, count](const auto& stored, const auto& changed, const auto& copies,
                                             auto convert) {
    return [&split, &stored, &changed, &copies, convert, nv, count](const ByteSink& w) {
      using T = std::decay_t<decltype(stored[0])>;
      std::size_t next = 0;
      stream<T>(w, count, [&](std::size_t i) {
        if (i >= nv) return convert(copies[i - nv]);
        if (next < split.changed_vertices.size() && split.changed_vertices[next] == i) return convert(changed[next++]);
        return convert(stored.empty() ? T(0) : stored[i]);
      });
    };
  };
  if (options.normals && !mesh.normals.empty()) {
    out.attributes += ",\"NORMAL\":";
    const int view = layout.view(count * sizeof(glm::vec3), kArrayBuffer,
                                 attribute(mesh.normals, split.changed_normals, split.copy_normals,
                                           [axes](glm::vec3 n) { return unit_normal(axes(n)); }));
    append_number(out.attributes, static_cast<std::size_t>(layout.accessor(view, count, kFloat, "VEC3")));
  }
  // The bark's split says whether it has texture coordinates (per vertex, or per corner);
  // the leaves are written unsplit, with their vertex UVs.
  if (options.uvs && (split.uvs || !mesh.uvs.empty())) {
    out.attributes += ",\"TEXCOORD_0\":";
    const int view = layout.view(count * sizeof(glm::vec2), kArrayBuffer,
                                 attribute(mesh.uvs, split.changed_uvs, split.copy_uvs,
                                           [](glm::vec2 uv) { return glm::vec2(uv.x, 1.0f - uv.y); }));
    append_number(out.attributes, static_cast<std::size_t>(layout.accessor(view, count, kFloat, "VEC2")));
  }
  if (wind && vertex_elements) {
    const std::vector<std::uint32_t>& of = *vertex_elements;
    add_wind_attributes(
        layout, out.attributes, *wind, count,
        [&of, &split, nv](std::size_t i) { return of[i < nv ? i : split.copy_source[i - nv]]; }, true);
  }
  const std::size_t corners = 3 * mesh.triangles.size();
  const int indices =
      layout.view(corners * sizeof(std::uint32_t), kElementArrayBuffer, [&mesh, &split, corners](const ByteSink& w) {
        std::size_t next = 0;
        stream<std::uint32_t>(w, corners, [&](std::size_t c) {
          if (next < split.moved_corners.size() && split.moved_corners[next].first == c)
            return split.moved_corners[next++].second;
          return mesh.triangles[c / 3][c % 3];
        });
      });
  out.indices = layout.accessor(indices, corners, kUnsignedInt, "SCALAR");
  return out;
}

struct GlbMaterial {
  std::string name;
  glm::vec3 srgb;
  double roughness;
  bool double_sided;
};

struct GlbNode {
  std::string name;
  int mesh;
  std::string extensions;  // "" or ,"extensions":{...}
};

// Everything the file holds, kept alive until it is written.
struct GlbScene {
  std::vector<detail::RenderSplit> splits;  // referenced by the layout
  GlbLayout layout;
  std::string header;  // the GLB header, the JSON chunk and the BIN chunk's header
};

// Every vertex and instance names an element the scene has.
void check_wind_data(const MeshScene& scene) {
  const WindVertexData& wind = scene.wind;
  const auto check = [&wind](const std::vector<std::uint32_t>& of, std::size_t count, const char* what) {
    if (count == 0) return;
    if (of.size() != count)
      throw InvalidParameter(std::string("glb: wind data for ") + std::to_string(of.size()) + " " + what +
                             ", the scene has " + std::to_string(count));
    for (const std::uint32_t e : of)
      if (e >= wind.elements.size())
        throw InvalidParameter(std::string("glb: wind data: a ") + what + " names element " + std::to_string(e) +
                               " of " + std::to_string(wind.elements.size()));
  };
  check(wind.bark, scene.bark.positions.size(), "bark vertices");
  check(wind.leaves, scene.merged_leaves.positions.size(), "merged-leaf vertices");
  check(wind.instances, scene.leaf_prototype.empty() ? 0 : scene.leaf_instances.size(), "leaf instances");
}

void compose(const MeshScene& scene, const MeshWriteOptions& options, GlbScene& out) {
  const bool bark = !scene.bark.empty();
  const bool merged = !scene.merged_leaves.empty();
  const bool instanced = !scene.leaf_instances.empty() && !scene.leaf_prototype.empty();
  std::vector<GlbMaterial> materials{{"bark", scene.bark_color, 0.9, false}};
  if (merged || instanced) materials.push_back({"leaves", scene.leaf_color, 0.7, true});
  constexpr int kBarkMaterial = 0, kLeafMaterial = 1;

  const WindVertexData* wind = scene.wind.empty() ? nullptr : &scene.wind;
  if (wind) check_wind_data(scene);
  // Reserved up front: the layout points into these.
  out.splits.reserve(3);
  std::vector<GlbMesh> meshes;
  std::vector<GlbNode> nodes;
  if (bark) {
    const detail::RenderSplit& split =
        out.splits.emplace_back(detail::plan_render_split(scene.bark, scene.bark_uv_poles, scene.bark_faceted));
    meshes.push_back(
        add_mesh(out.layout, "bark", scene.bark, split, true, kBarkMaterial, options, wind, &scene.wind.bark));
    nodes.push_back({"bark", static_cast<int>(meshes.size() - 1), {}});
  }
  if (merged) {
    const detail::RenderSplit& none = out.splits.emplace_back();
    meshes.push_back(add_mesh(out.layout, "leaves", scene.merged_leaves, none, true, kLeafMaterial, options, wind,
                              &scene.wind.leaves));
    nodes.push_back({"leaves", static_cast<int>(meshes.size() - 1), {}});
  }
  if (instanced) {
    // The prototype stays in its own space; each instance maps it into Y-up world space:
    // world' = C p + (C R) s v, C the Z-up to Y-up rotation.
    const detail::RenderSplit& none = out.splits.emplace_back();
    meshes.push_back(add_mesh(out.layout, "leaves", scene.leaf_prototype, none, false, kLeafMaterial, options));
    const std::vector<LeafInstance>& leaves = scene.leaf_instances;
    const std::size_t n = leaves.size();
    const auto per_leaf = [&out, &leaves, n](const char* type, std::size_t bytes, auto element) {
      const int view = out.layout.view(n * bytes, 0, [&leaves, n, element](const ByteSink& w) {
        stream<decltype(element(leaves[0]))>(w, n, [&](std::size_t i) { return element(leaves[i]); });
      });
      return out.layout.accessor(view, n, kFloat, type);
    };
    const int t = per_leaf("VEC3", sizeof(glm::vec3), [](const LeafInstance& l) { return to_y_up(l.position); });
    const int r = per_leaf("VEC4", sizeof(glm::vec4), [](const LeafInstance& l) {
      const glm::quat q = glm::normalize(kToYUp * l.rotation);
      return glm::vec4(q.x, q.y, q.z, q.w);
    });
    const int s = per_leaf("VEC3", sizeof(glm::vec3), [](const LeafInstance& l) { return glm::vec3(l.scale); });
    std::string ext = ",\"extensions\":{\"EXT_mesh_gpu_instancing\":{\"attributes\":{\"ROTATION\":";
    append_number(ext, static_cast<std::size_t>(r));
    ext += ",\"SCALE\":";
    append_number(ext, static_cast<std::size_t>(s));
    ext += ",\"TRANSLATION\":";
    append_number(ext, static_cast<std::size_t>(t));
    if (wind) {
      const std::vector<std::uint32_t>& of = scene.wind.instances;
      add_wind_attributes(
          out.layout, ext, *wind, n, [&of](std::size_t i) { return of[i]; }, false);
    }
    ext += "}}}";
    nodes.push_back({"leaves", static_cast<int>(meshes.size() - 1), std::move(ext)});
  }

  // With leaves both merged and instanced, the default scene shows the merged leaves (every
  // importer draws them) and a second scene the instances (for an engine that asks for it),
  // each with its own bark node over the one bark mesh.
  std::vector<std::vector<std::size_t>> scenes(1);
  std::vector<std::string> scene_names;
  if (merged && instanced) {
    scene_names = {"leaves merged", "leaves instanced"};
    const std::size_t instances = nodes.size() - 1;  // the instanced leaves come last
    for (std::size_t i = 0; i < instances; ++i) scenes[0].push_back(i);
    scenes.emplace_back();
    if (bark) {
      nodes.push_back(nodes[0]);
      scenes[1].push_back(nodes.size() - 1);
    }
    scenes[1].push_back(instances);
  } else {
    for (std::size_t i = 0; i < nodes.size(); ++i) scenes[0].push_back(i);
  }
  std::string json = "{\"asset\":{\"generator\":\"treekit\",\"version\":\"2.0\"}";
  if (instanced) json += ",\"extensionsUsed\":[\"EXT_mesh_gpu_instancing\"]";
  json += ",\"scene\":0,\"scenes\":[";
  for (std::size_t k = 0; k < scenes.size(); ++k) {
    json += k ? ",{" : "{";
    if (!scene_names.empty()) {
      json += "\"name\":";
      append_string(json, scene_names[k]);
      json += ',';
    }
    json += "\"nodes\":[";
    for (std::size_t i = 0; i < scenes[k].size(); ++i) {
      if (i) json += ',';
      append_number(json, scenes[k][i]);
    }
    json += "]}";
  }
  json += "],\"nodes\":[";
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    json += i ? ",{\"mesh\":" : "{\"mesh\":";
    append_number(json, static_cast<std::size_t>(nodes[i].mesh));
    json += ",\"name\":";
    append_string(json, nodes[i].name);
    json += nodes[i].extensions;
    json += '}';
  }
  json += "],\"meshes\":[";
  for (std::size_t i = 0; i < meshes.size(); ++i) {
    json += i ? ",{\"name\":" : "{\"name\":";
    append_string(json, meshes[i].name);
    json += ",\"primitives\":[{\"attributes\":{";
    json += meshes[i].attributes;
    json += "},\"indices\":";
    append_number(json, static_cast<std::size_t>(meshes[i].indices));
    json += ",\"material\":";
    append_number(json, static_cast<std::size_t>(meshes[i].material));
    json += ",\"mode\":4}]}";
  }
  json += "],\"materials\":[";
  for (std::size_t i = 0; i < materials.size(); ++i) {
    const GlbMaterial& m = materials[i];
    json += i ? ",{\"name\":" : "{\"name\":";
    append_string(json, m.name);
    json += ",\"pbrMetallicRoughness\":{\"baseColorFactor\":[";
    for (int k = 0; k < 3; ++k) {
      append_number(json, gltf::srgb_to_linear(m.srgb[k]));
      json += ',';
    }
    json += "1.0],\"metallicFactor\":0.0,\"roughnessFactor\":";
    append_number(json, m.roughness);
    json += '}';
    if (m.double_sided) json += ",\"doubleSided\":true";
    json += '}';
  }
  json += "],";
  out.layout.append_views_json(json);
  json += ",\"buffers\":[{\"byteLength\":";
  append_number(json, out.layout.binary_size());
  json += "}]}";
  json.resize((json.size() + 3) / 4 * 4, ' ');  // the JSON chunk is padded with spaces

  const std::uint64_t total = 12 + 8 + json.size() + 8 + out.layout.binary_size();
  if (total > std::numeric_limits<std::uint32_t>::max())
    throw FileError("glb: the scene needs " + std::to_string(total) + " bytes, beyond GLB's 4 GiB");
  auto put32 = [&](std::uint32_t v) {
    char b[4];
    std::memcpy(b, &v, 4);  // GLB is little-endian, as is every host treekit builds on
    out.header.append(b, 4);
  };
  out.header.reserve(28 + json.size());
  out.header = "glTF";
  put32(2);
  put32(static_cast<std::uint32_t>(total));
  put32(static_cast<std::uint32_t>(json.size()));
  put32(0x4E4F534Au);  // "JSON"
  out.header += json;
  put32(static_cast<std::uint32_t>(out.layout.binary_size()));
  put32(0x004E4942u);  // "BIN\0"
}

void write_to(const GlbScene& glb, const ByteSink& write) {
  write(std::as_bytes(std::span(glb.header.data(), glb.header.size())));
  glb.layout.write_binary(write);
}

}  // namespace

std::vector<std::byte> encode_glb(const MeshScene& scene, const MeshWriteOptions& options) {
  GlbScene glb;
  compose(scene, options, glb);
  std::vector<std::byte> out;
  out.reserve(glb.header.size() + glb.layout.binary_size());
  write_to(glb, [&out](std::span<const std::byte> bytes) { out.insert(out.end(), bytes.begin(), bytes.end()); });
  return out;
}

void write_glb(const std::filesystem::path& path, const MeshScene& scene, const MeshWriteOptions& options) {
  GlbScene glb;
  compose(scene, options, glb);
  write_file_atomically(path, [&glb](const ByteSink& write) { write_to(glb, write); });
}

}  // namespace treekit
