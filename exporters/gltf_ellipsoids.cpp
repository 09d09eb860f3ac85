// Exporter plugin: the kernels as glTF 2.0 binary (.glb) ellipsoids for Blender 3.x and other viewers:
// one merged mesh of low-poly ellipsoids (a UV sphere of 6 rings x 8 segments, 42 vertices and 80
// triangles each) with POSITION, NORMAL and COLOR_0 (viridis of the value over the ensemble's range) and
// one material. Each ellipsoid is the kernel's 0.25 iso-surface, c + R diag(a, b, c) u for unit-sphere
// points u, with egk's (x, y, z) written as glTF's (x, z, -y) (glTF is +Y up; importers map it back).
// Twins are written once. Blender 3.4 (Debian 12): import with import_shading='SMOOTH' or
// 'FLAT'; its default 'NORMALS' fails on the numpy Debian ships.
#include <tiny_gltf.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

#include "atomic_file.hpp"
#include "common.hpp"
#include "egk/egk_plugin.h"

namespace {

struct Sphere {
  std::vector<float> points;  // unit sphere, xyz
  std::vector<std::uint32_t> triangles;
};

Sphere uv_sphere(int rings, int segments) {
  Sphere s;
  s.points.insert(s.points.end(), {0.f, 0.f, 1.f});
  for (int r = 1; r < rings; ++r) {
    const double theta = M_PI * r / rings;
    for (int k = 0; k < segments; ++k) {
      const double phi = 2.0 * M_PI * k / segments;
      s.points.insert(s.points.end(), {float(std::sin(theta) * std::cos(phi)),
                                       float(std::sin(theta) * std::sin(phi)), float(std::cos(theta))});
    }
  }
  s.points.insert(s.points.end(), {0.f, 0.f, -1.f});
  const std::uint32_t bottom = std::uint32_t(s.points.size() / 3 - 1);
  auto ring = [&](int r, int k) { return std::uint32_t(1 + (r - 1) * segments + (k % segments)); };
  for (int k = 0; k < segments; ++k) s.triangles.insert(s.triangles.end(), {0u, ring(1, k), ring(1, k + 1)});
  for (int r = 1; r + 1 < rings; ++r)
    for (int k = 0; k < segments; ++k)
      s.triangles.insert(s.triangles.end(), {ring(r, k), ring(r + 1, k), ring(r + 1, k + 1), ring(r, k),
                                             ring(r + 1, k + 1), ring(r, k + 1)});
  for (int k = 0; k < segments; ++k)
    s.triangles.insert(s.triangles.end(), {bottom, ring(rings - 1, k + 1), ring(rings - 1, k)});
  return s;
}

template <class T>
std::size_t append(std::vector<unsigned char>& buffer, const std::vector<T>& data) {
  while (buffer.size() % 4) buffer.push_back(0);
  const std::size_t offset = buffer.size();
  const auto* bytes = reinterpret_cast<const unsigned char*>(data.data());
  buffer.insert(buffer.end(), bytes, bytes + data.size() * sizeof(T));
  return offset;
}

egk_status write_glb(egk_ensemble ensemble, const char* path, const egk_export_options* options) {
  (void)options;
  std::vector<egk_kernel> kernels;
  double lo = 0.0, hi = 0.0;
  const egk_status status = egk_exporters::data_kernels(ensemble, kernels, &lo, &hi);
  if (status != EGK_OK) return status;
  if (kernels.empty()) return egk_plugin_error(EGK_ERROR_INVALID_ARGUMENT, "glb: no kernels");
  const Sphere sphere = uv_sphere(6, 8);
  const std::size_t per = sphere.points.size() / 3;
  std::vector<float> positions, normals, colors;
  std::vector<std::uint32_t> indices;
  positions.reserve(kernels.size() * per * 3);
  normals.reserve(kernels.size() * per * 3);
  colors.reserve(kernels.size() * per * 4);
  indices.reserve(kernels.size() * sphere.triangles.size());
  float min[3] = {HUGE_VALF, HUGE_VALF, HUGE_VALF}, max[3] = {-HUGE_VALF, -HUGE_VALF, -HUGE_VALF};
  const double span = hi > lo ? hi - lo : 1.0;
  for (std::size_t n = 0; n < kernels.size(); ++n) {
    const egk_kernel& k = kernels[n];
    double srgb[3];
    egk_exporters::viridis((k.value - lo) / span, srgb);
    float rgba[4] = {0, 0, 0, 1};
    for (int c = 0; c < 3; ++c) rgba[c] = float(std::pow(srgb[c], 2.2));  // COLOR_0 is linear
    for (std::size_t v = 0; v < per; ++v) {
      const float* u = &sphere.points[3 * v];
      double p[3], nrm[3];
      for (int r = 0; r < 3; ++r) {
        p[r] = k.center[r], nrm[r] = 0.0;
        for (int a = 0; a < 3; ++a) {
          p[r] += k.rotation[3 * r + a] * k.axes[a] * u[a];
          nrm[r] += k.rotation[3 * r + a] * u[a] / k.axes[a];  // normal of the ellipsoid: R diag(1/a) u
        }
      }
      // glTF is +Y up: egk's (x, y, z) is written as (x, z, -y), which Blender's importer maps back to
      // (x, y, z), so the ellipsoids line up with the OpenVDB export.
      const double gp[3] = {p[0], p[2], -p[1]}, gn[3] = {nrm[0], nrm[2], -nrm[1]};
      for (int r = 0; r < 3; ++r) {
        positions.push_back(float(gp[r]));
        normals.push_back(float(gn[r]));
        min[r] = std::min(min[r], float(gp[r])), max[r] = std::max(max[r], float(gp[r]));
      }
      float* unit = &normals[normals.size() - 3];
      const float length = std::sqrt(unit[0] * unit[0] + unit[1] * unit[1] + unit[2] * unit[2]);
      for (int r = 0; r < 3; ++r) unit[r] /= length;
      colors.insert(colors.end(), rgba, rgba + 4);
    }
    for (std::uint32_t index : sphere.triangles) indices.push_back(std::uint32_t(n * per) + index);
  }

  tinygltf::Model model;
  tinygltf::Buffer buffer;
  const std::size_t position_offset = append(buffer.data, positions),
                    normal_offset = append(buffer.data, normals), color_offset = append(buffer.data, colors),
                    index_offset = append(buffer.data, indices);
  model.buffers.push_back(buffer);
  auto view = [&](std::size_t offset, std::size_t bytes, int target) {
    tinygltf::BufferView v;
    v.buffer = 0, v.byteOffset = offset, v.byteLength = bytes, v.target = target;
    model.bufferViews.push_back(v);
    return int(model.bufferViews.size() - 1);
  };
  auto accessor = [&](int buffer_view, int component, std::size_t elements, int type) {
    tinygltf::Accessor a;
    a.bufferView = buffer_view, a.componentType = component, a.count = elements, a.type = type;
    model.accessors.push_back(a);
    return int(model.accessors.size() - 1);
  };
  const std::size_t vertices = positions.size() / 3;
  const int position = accessor(view(position_offset, positions.size() * 4, TINYGLTF_TARGET_ARRAY_BUFFER),
                                TINYGLTF_COMPONENT_TYPE_FLOAT, vertices, TINYGLTF_TYPE_VEC3);
  model.accessors[position].minValues = {min[0], min[1], min[2]};
  model.accessors[position].maxValues = {max[0], max[1], max[2]};
  const int normal = accessor(view(normal_offset, normals.size() * 4, TINYGLTF_TARGET_ARRAY_BUFFER),
                              TINYGLTF_COMPONENT_TYPE_FLOAT, vertices, TINYGLTF_TYPE_VEC3);
  const int color = accessor(view(color_offset, colors.size() * 4, TINYGLTF_TARGET_ARRAY_BUFFER),
                             TINYGLTF_COMPONENT_TYPE_FLOAT, vertices, TINYGLTF_TYPE_VEC4);
  const int index = accessor(view(index_offset, indices.size() * 4, TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER),
                             TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT, indices.size(), TINYGLTF_TYPE_SCALAR);
  tinygltf::Material material;
  material.name = "egk kernels";
  material.pbrMetallicRoughness.metallicFactor = 0.0;
  material.pbrMetallicRoughness.roughnessFactor = 0.8;
  model.materials.push_back(material);
  tinygltf::Primitive primitive;
  primitive.attributes = {{"POSITION", position}, {"NORMAL", normal}, {"COLOR_0", color}};
  primitive.indices = index;
  primitive.material = 0;
  primitive.mode = TINYGLTF_MODE_TRIANGLES;
  tinygltf::Mesh mesh;
  mesh.name = "kernels";
  mesh.primitives.push_back(primitive);
  model.meshes.push_back(mesh);
  tinygltf::Node node;
  node.mesh = 0;
  node.name = "egk kernels";
  model.nodes.push_back(node);
  tinygltf::Scene scene;
  scene.nodes.push_back(0);
  model.scenes.push_back(scene);
  model.defaultScene = 0;
  model.asset.version = "2.0";
  model.asset.generator = std::string("egk ") + egk_version_string();

  return egk_exporters::write_atomically_by_name(path, [&](const std::string& temporary) {
    tinygltf::TinyGLTF writer;
    if (!writer.WriteGltfSceneToFile(&model, temporary, true, true, false, true))
      return egk_plugin_error(EGK_ERROR_IO, "glb: writing %s failed", path);
    return EGK_OK;
  });
}

const egk_exporter_desc kExporters[] = {
    {"glb", "glb", "glTF 2.0 binary: one merged mesh of low-poly kernel ellipsoids coloured by value",
     write_glb}};
const egk_plugin_desc kPlugin = {EGK_PLUGIN_ABI_VERSION, "gltf", 0, nullptr, 1, kExporters};

}  // namespace

extern "C" EGK_PLUGIN_EXPORT const egk_plugin_desc* egk_plugin_entry(void) {
  return &kPlugin;
}
