// Exporter plugin: the kernels as glTF 2.0 binary (.glb) ellipsoids, in one of two layouts:
// - merged (default, for Blender 3.x, whose importer has no EXT_mesh_gpu_instancing and is slow with tens of
//   thousands of nodes): one mesh of low-poly ellipsoids (a UV sphere of options->sphere_rings x
//   sphere_segments, default 6 x 8: 42 vertices and 80 triangles each) with POSITION, NORMAL, COLOR_0
//   (viridis of the value over the ensemble's range, linear, unsigned bytes) and one material;
// - instancing (options->gltf_instancing): one unit UV sphere drawn once per kernel through
//   EXT_mesh_gpu_instancing (TRANSLATION, ROTATION, SCALE per instance; listed as required). glTF has no
//   per-instance colour, so the kernels are binned into 16 value classes, one node + material each.
// - splats (options->gltf_splats): one POINTS primitive of 3D Gaussian splats through KHR_gaussian_splatting
//   (the Release Candidate revision): per kernel POSITION (centre), KHR_gaussian_splatting:ROTATION (unit
//   quaternion x y z w of M R, M the axis change below), :SCALE (linear sigma_j = a_j / sqrt(2 ln 4), as the
//   PLY exporter's), :OPACITY (linear alpha, the PLY exporter's before its logit), :SH_DEGREE_0_COEF_0 ((rgb
//   - 0.5) / C0, rgb the viridis sRGB colour; colorSpace srgb_rec709_display) and COLOR_0 (the fallback point
//   colour: rgb decoded to linear, alpha = opacity). Listed as used, not required: a loader without it draws
//   a point cloud.
// Each ellipsoid is the kernel's iso-surface at options->iso_level (default 0.25: the fitted ellipsoid),
// c + R diag(s a, s b, s c) u for unit-sphere points u with s = sqrt(ln level / ln 0.25). egk's (x, y, z) is
// written as glTF's (x, z, -y) (glTF is +Y up; importers map it back, so the mesh lines up with the vdb).
// Twins are written once; the thinning options (every, value range, region) apply.
// Blender 3.4 (Debian 12): import with import_shading='SMOOTH' or 'FLAT'; its default 'NORMALS' fails on
// the numpy Debian ships.
#include <tiny_gltf.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <string>
#include <vector>

#include <fstream>

#include "write_atomic.hpp"
#include "write_common.hpp"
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

// egk (x, y, z) -> glTF (x, z, -y): a proper rotation (det +1).
void to_gltf(const double p[3], double g[3]) {
  g[0] = p[0], g[1] = p[2], g[2] = -p[1];
}

// The glTF document under construction: one buffer, views and accessors appended in order.
class Document {
 public:
  Document() { model_.buffers.emplace_back(); }

  template <class T>
  int accessor(const std::vector<T>& data, int component, int type, std::size_t count, int target,
               bool normalized = false) {
    std::vector<unsigned char>& buffer = model_.buffers[0].data;
    while (buffer.size() % 4) buffer.push_back(0);
    tinygltf::BufferView view;
    view.buffer = 0, view.byteOffset = buffer.size(), view.byteLength = data.size() * sizeof(T);
    view.target = target;
    const auto* bytes = reinterpret_cast<const unsigned char*>(data.data());
    buffer.insert(buffer.end(), bytes, bytes + data.size() * sizeof(T));
    model_.bufferViews.push_back(view);
    tinygltf::Accessor a;
    a.bufferView = int(model_.bufferViews.size() - 1), a.componentType = component, a.count = count;
    a.type = type, a.normalized = normalized;
    model_.accessors.push_back(a);
    return int(model_.accessors.size() - 1);
  }

  // POSITION needs its bounds.
  int positions(const std::vector<float>& xyz) {
    const int index = accessor(xyz, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, xyz.size() / 3,
                               TINYGLTF_TARGET_ARRAY_BUFFER);
    std::vector<double> lo(3, HUGE_VAL), hi(3, -HUGE_VAL);
    for (std::size_t i = 0; i < xyz.size(); ++i)
      lo[i % 3] = std::min(lo[i % 3], double(xyz[i])), hi[i % 3] = std::max(hi[i % 3], double(xyz[i]));
    model_.accessors[index].minValues = lo, model_.accessors[index].maxValues = hi;
    return index;
  }

  int material(const std::string& name, const double linear_rgb[3], bool vertex_colours) {
    tinygltf::Material m;
    m.name = name;
    m.pbrMetallicRoughness.baseColorFactor = {vertex_colours ? 1.0 : linear_rgb[0],
                                              vertex_colours ? 1.0 : linear_rgb[1],
                                              vertex_colours ? 1.0 : linear_rgb[2], 1.0};
    m.pbrMetallicRoughness.metallicFactor = 0.0;
    m.pbrMetallicRoughness.roughnessFactor = 0.8;
    model_.materials.push_back(m);
    return int(model_.materials.size() - 1);
  }

  int mesh(const std::string& name, const std::map<std::string, int>& attributes, int indices, int material) {
    tinygltf::Primitive primitive;
    primitive.attributes = attributes;
    primitive.indices = indices, primitive.material = material, primitive.mode = TINYGLTF_MODE_TRIANGLES;
    tinygltf::Mesh m;
    m.name = name;
    m.primitives.push_back(primitive);
    model_.meshes.push_back(m);
    return int(model_.meshes.size() - 1);
  }

  int points(const std::string& name, const std::map<std::string, int>& attributes,
             const tinygltf::Value& extension) {
    tinygltf::Primitive primitive;
    primitive.attributes = attributes;
    primitive.mode = TINYGLTF_MODE_POINTS;
    primitive.extensions["KHR_gaussian_splatting"] = extension;
    tinygltf::Mesh m;
    m.name = name;
    m.primitives.push_back(primitive);
    model_.meshes.push_back(m);
    return int(model_.meshes.size() - 1);
  }

  int node(const std::string& name, int mesh) {
    tinygltf::Node n;
    n.name = name, n.mesh = mesh;
    model_.nodes.push_back(n);
    return int(model_.nodes.size() - 1);
  }

  tinygltf::Model& model() { return model_; }

  egk_status write(const char* path) {
    tinygltf::Scene scene;
    scene.nodes.push_back(0);
    model_.scenes.push_back(scene);
    model_.defaultScene = 0;
    model_.asset.version = "2.0";
    model_.asset.generator = std::string("egk ") + egk_version_string();
    return egk_write::write_atomically_by_name(path, [&](const std::string& temporary) {
      // tinygltf's own file writer ignores stream errors (a full disk gave "success"): write through a
      // stream we own and check it after the close, which flushes.
      std::ofstream stream(temporary, std::ios::binary | std::ios::trunc);
      tinygltf::TinyGLTF writer;
      const bool written = stream && writer.WriteGltfSceneToStream(&model_, stream, false, true);
      stream.close();
      if (!written || stream.fail())
        return egk_plugin_error(EGK_ERROR_IO, "writing %s failed: %s", path, std::strerror(errno));
      return EGK_OK;
    });
  }

 private:
  tinygltf::Model model_;
};

// Viridis of the normalised value, as linear RGB (glTF colours are linear).
void linear_colour(double t, double rgb[3]) {
  egk_write::viridis(t, rgb);
  for (int c = 0; c < 3; ++c) rgb[c] = std::pow(rgb[c], 2.2);
}

// The sRGB transfer function undone (IEC 61966-2-1), for COLOR_0, which glTF defines as linear.
double srgb_to_linear(double c) {
  return c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4);
}

// The rotation M R in glTF's frame, M the axis change of to_gltf: glTF vector = M R (egk's local vector).
void rotation_in_gltf(const egk_kernel& k, double mr[9]) {
  for (int col = 0; col < 3; ++col) {
    const double column[3] = {k.rotation[col], k.rotation[3 + col], k.rotation[6 + col]};
    double mapped[3];
    to_gltf(column, mapped);
    for (int r = 0; r < 3; ++r) mr[3 * r + col] = mapped[r];
  }
}

// The merged layout: every ellipsoid's vertices transformed into one mesh.
egk_status write_merged(const std::vector<egk_kernel>& kernels, double lo, double span, double scale,
                        const Sphere& sphere, const char* path) {
  const std::size_t per = sphere.points.size() / 3;
  std::vector<float> positions, normals;
  std::vector<std::uint8_t> colours;
  std::vector<std::uint32_t> indices;
  positions.reserve(kernels.size() * per * 3);
  normals.reserve(kernels.size() * per * 3);
  colours.reserve(kernels.size() * per * 4);
  indices.reserve(kernels.size() * sphere.triangles.size());
  for (std::size_t n = 0; n < kernels.size(); ++n) {
    const egk_kernel& k = kernels[n];
    double rgb[3];
    linear_colour((k.value - lo) / span, rgb);
    const std::uint8_t rgba[4] = {std::uint8_t(std::lround(255.0 * rgb[0])),
                                  std::uint8_t(std::lround(255.0 * rgb[1])),
                                  std::uint8_t(std::lround(255.0 * rgb[2])), 255};
    for (std::size_t v = 0; v < per; ++v) {
      const float* u = &sphere.points[3 * v];
      double p[3], nrm[3], g[3], gn[3];
      for (int r = 0; r < 3; ++r) {
        p[r] = k.center[r], nrm[r] = 0.0;
        for (int a = 0; a < 3; ++a) {
          p[r] += k.rotation[3 * r + a] * scale * k.axes[a] * u[a];
          nrm[r] += k.rotation[3 * r + a] * u[a] / k.axes[a];  // normal of the ellipsoid: R diag(1/a) u
        }
      }
      to_gltf(p, g), to_gltf(nrm, gn);
      const double length = std::sqrt(gn[0] * gn[0] + gn[1] * gn[1] + gn[2] * gn[2]);
      for (int r = 0; r < 3; ++r) positions.push_back(float(g[r])), normals.push_back(float(gn[r] / length));
      colours.insert(colours.end(), rgba, rgba + 4);
    }
    for (std::uint32_t index : sphere.triangles) indices.push_back(std::uint32_t(n * per) + index);
  }
  Document doc;
  const std::size_t vertices = positions.size() / 3;
  const int position = doc.positions(positions);
  const int normal = doc.accessor(normals, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, vertices,
                                  TINYGLTF_TARGET_ARRAY_BUFFER);
  const int colour = doc.accessor(colours, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, TINYGLTF_TYPE_VEC4,
                                  vertices, TINYGLTF_TARGET_ARRAY_BUFFER, true);
  const int index = doc.accessor(indices, TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT, TINYGLTF_TYPE_SCALAR,
                                 indices.size(), TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
  const double white[3] = {1, 1, 1};
  const int material = doc.material("egk kernels", white, true);
  const int mesh =
      doc.mesh("kernels", {{"POSITION", position}, {"NORMAL", normal}, {"COLOR_0", colour}}, index, material);
  doc.node("egk kernels", mesh);
  return doc.write(path);
}

// The instancing layout: one unit sphere, EXT_mesh_gpu_instancing, one node per value class.
constexpr int kValueClasses = 16;

egk_status write_instanced(const std::vector<egk_kernel>& kernels, double lo, double span, double scale,
                           const Sphere& sphere, const char* path) {
  Document doc;
  std::vector<std::uint32_t> triangles(sphere.triangles.begin(), sphere.triangles.end());
  const std::size_t vertices = sphere.points.size() / 3;
  const int position = doc.positions(sphere.points);
  const int normal = doc.accessor(sphere.points, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, vertices,
                                  TINYGLTF_TARGET_ARRAY_BUFFER);  // a unit sphere's normal is its point
  const int index = doc.accessor(triangles, TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT, TINYGLTF_TYPE_SCALAR,
                                 triangles.size(), TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
  std::vector<std::vector<const egk_kernel*>> classes(kValueClasses);
  for (const egk_kernel& k : kernels)
    classes[std::clamp(int((k.value - lo) / span * kValueClasses), 0, kValueClasses - 1)].push_back(&k);
  const int root = doc.node("egk kernels", -1);
  for (int c = 0; c < kValueClasses; ++c) {
    if (classes[c].empty()) continue;
    std::vector<float> translation, rotation, scales;
    for (const egk_kernel* k : classes[c]) {
      // Instance transform: glTF point = M c + (M R) diag(s a) u, with M the axis change of to_gltf.
      double g[3], mr[9];
      to_gltf(k->center, g);
      rotation_in_gltf(*k, mr);
      double q[4];  // w, x, y, z
      egk_write::kernel_quaternion(mr, q);
      translation.insert(translation.end(), {float(g[0]), float(g[1]), float(g[2])});
      rotation.insert(rotation.end(), {float(q[1]), float(q[2]), float(q[3]), float(q[0])});  // glTF: x y z w
      scales.insert(scales.end(),
                    {float(scale * k->axes[0]), float(scale * k->axes[1]), float(scale * k->axes[2])});
    }
    const std::size_t n = classes[c].size();
    tinygltf::Value::Object attributes;
    attributes["TRANSLATION"] =
        tinygltf::Value(doc.accessor(translation, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, n, 0));
    attributes["ROTATION"] =
        tinygltf::Value(doc.accessor(rotation, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC4, n, 0));
    attributes["SCALE"] =
        tinygltf::Value(doc.accessor(scales, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, n, 0));
    double rgb[3];
    linear_colour((c + 0.5) / kValueClasses, rgb);
    const std::string name =
        "egk kernels, value class " + std::to_string(c + 1) + "/" + std::to_string(kValueClasses);
    const int material = doc.material(name, rgb, false);
    const int mesh = doc.mesh(name, {{"POSITION", position}, {"NORMAL", normal}}, index, material);
    const int node = doc.node(name, mesh);
    tinygltf::Value::Object extension;
    extension["attributes"] = tinygltf::Value(attributes);
    doc.model().nodes[node].extensions["EXT_mesh_gpu_instancing"] = tinygltf::Value(extension);
    doc.model().nodes[root].children.push_back(node);
  }
  doc.model().extensionsUsed.push_back("EXT_mesh_gpu_instancing");
  doc.model().extensionsRequired.push_back("EXT_mesh_gpu_instancing");
  return doc.write(path);
}

// The splat layout: one POINTS primitive with KHR_gaussian_splatting's attributes, a splat per kernel.
// Our kernel 0.25^((x-c)^T Q (x-c)) is exp(-1/2 (x-c)^T Sigma^-1 (x-c)) with Sigma^-1 = 2 ln 4 Q, so
// Sigma = R diag(sigma^2) R^T with sigma_j = a_j / sqrt(2 ln 4); in glTF's frame (M R) diag(sigma^2) (M R)^T.
egk_status write_splats(const std::vector<egk_kernel>& kernels, double lo, double span, const char* path) {
  const double sigma_factor = 1.0 / std::sqrt(2.0 * std::log(4.0));
  const double sh0 = 0.28209479177387814;  // the degree-0 real spherical harmonic, 1 / (2 sqrt(pi))
  std::vector<float> positions, rotations, scales, opacities, dc;
  std::vector<std::uint8_t> colours;
  positions.reserve(3 * kernels.size()), rotations.reserve(4 * kernels.size());
  scales.reserve(3 * kernels.size()), opacities.reserve(kernels.size()), dc.reserve(3 * kernels.size());
  colours.reserve(4 * kernels.size());
  for (const egk_kernel& k : kernels) {
    double g[3], mr[9], q[4];  // q: w, x, y, z
    to_gltf(k.center, g);
    rotation_in_gltf(k, mr);
    egk_write::kernel_quaternion(mr, q);
    const double t = (k.value - lo) / span;
    const double alpha = std::clamp(k.amplitude * (0.05 + 0.9 * t), 1e-4, 0.9999);
    double rgb[3];
    egk_write::viridis(t, rgb);
    positions.insert(positions.end(), {float(g[0]), float(g[1]), float(g[2])});
    rotations.insert(rotations.end(), {float(q[1]), float(q[2]), float(q[3]), float(q[0])});  // x y z w
    for (int a = 0; a < 3; ++a) scales.push_back(float(k.axes[a] * sigma_factor));
    opacities.push_back(float(alpha));
    for (int c = 0; c < 3; ++c) dc.push_back(float((rgb[c] - 0.5) / sh0));
    for (int c = 0; c < 3; ++c) colours.push_back(std::uint8_t(std::lround(255.0 * srgb_to_linear(rgb[c]))));
    colours.push_back(std::uint8_t(std::lround(255.0 * alpha)));
  }
  Document doc;
  const std::size_t n = kernels.size();
  const int float_type = TINYGLTF_COMPONENT_TYPE_FLOAT, vertices = TINYGLTF_TARGET_ARRAY_BUFFER;
  const std::map<std::string, int> attributes = {
      {"POSITION", doc.positions(positions)},
      {"KHR_gaussian_splatting:ROTATION",
       doc.accessor(rotations, float_type, TINYGLTF_TYPE_VEC4, n, vertices)},
      {"KHR_gaussian_splatting:SCALE", doc.accessor(scales, float_type, TINYGLTF_TYPE_VEC3, n, vertices)},
      {"KHR_gaussian_splatting:OPACITY",
       doc.accessor(opacities, float_type, TINYGLTF_TYPE_SCALAR, n, vertices)},
      {"KHR_gaussian_splatting:SH_DEGREE_0_COEF_0",
       doc.accessor(dc, float_type, TINYGLTF_TYPE_VEC3, n, vertices)},
      {"COLOR_0",
       doc.accessor(colours, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, TINYGLTF_TYPE_VEC4, n, vertices, true)}};
  tinygltf::Value::Object extension;
  extension["kernel"] = tinygltf::Value(std::string("ellipse"));
  extension["colorSpace"] = tinygltf::Value(std::string("srgb_rec709_display"));
  doc.node("egk kernels", doc.points("kernels as Gaussian splats", attributes, tinygltf::Value(extension)));
  doc.model().extensionsUsed.push_back("KHR_gaussian_splatting");
  return doc.write(path);
}

egk_status write_glb(egk_ensemble ensemble, const char* path, const egk_export_options* options) {
  std::vector<egk_kernel> kernels;
  double lo = 0.0, hi = 0.0;
  const egk_status status = egk_write::selected_kernels(ensemble, options, kernels, &lo, &hi);
  if (status != EGK_OK) return status;
  const double span = hi > lo ? hi - lo : 1.0;
  if (options->gltf_splats) return write_splats(kernels, lo, span, path);
  const Sphere sphere = uv_sphere(options->sphere_rings, options->sphere_segments);
  const double scale = std::sqrt(std::log(options->iso_level) / std::log(0.25));
  return options->gltf_instancing ? write_instanced(kernels, lo, span, scale, sphere, path)
                                  : write_merged(kernels, lo, span, scale, sphere, path);
}

const egk_exporter_desc kExporters[] = {
    {"glb", "glb",
     "glTF 2.0 binary: kernel ellipsoids coloured by value (one merged mesh, or EXT_mesh_gpu_instancing), "
     "or KHR_gaussian_splatting splats",
     write_glb, nullptr}};

}  // namespace

EGK_EXPORTER_PLUGIN("gltf", kExporters)
