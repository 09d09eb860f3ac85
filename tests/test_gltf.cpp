// The glTF exporter decoded with tinygltf.
// Merged layout: every ellipsoid's vertices lie on its kernel's iso-surface, (x - c)^T Q (x - c) = q_level
// with q_level = ln(level) / ln(0.25) (1 for the default 0.25); vertex and triangle counts follow the UV
// sphere's resolution; COLOR_0 is normalised unsigned bytes, the viridis ends at the value extremes.
// Instancing layout: EXT_mesh_gpu_instancing's accessors have the types the extension prescribes, and each
// instance's T R S maps the unit sphere onto its kernel's ellipsoid: (M R_q S)(M R_q S)^T = R diag(a^2) R^T
// in egk's frame (M = the +Y-up axis change), translation = centre, each kernel drawn once, in the node of
// its value class. Thinning (every, value range, region) selects exactly the kernels a brute-force filter
// selects. Bad options are refused and leave no file.
// Splat layout (gltf_splats): one POINTS primitive with KHR_gaussian_splatting's attributes and types, the
// extension used but not required; per kernel, in order: POSITION = centre, a unit ROTATION quaternion and
// SCALE sigma_j = a_j / sqrt(2 ln 4) whose covariance C C^T (the extension's C = R(q) diag(s)) inverts the
// kernel's 2 ln 4 Q, OPACITY = the PLY exporter's alpha, SH_DEGREE_0_COEF_0 and COLOR_0 from the viridis
// colour; thinning applies. A struct of the size before gltf_splats (0.3 previews) writes meshes.
#include <tiny_gltf.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "egk/egk.h"

extern "C" {
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <cmocka.h>
}

namespace {

constexpr std::size_t kPoints = 200;

struct Fixture {
  std::vector<double> xyz, values;
  egk_context context = nullptr;
  egk_ensemble ensemble = nullptr;
  std::vector<egk_kernel> kernels;  // all kernels but the twin, in input order
};

std::string temp_path(const char* name) {
  static std::string folder;
  if (folder.empty()) {  // EGK_TEST_TMP, else a new folder under /tmp: never the working directory
    const char* given = std::getenv("EGK_TEST_TMP");
    char made[] = "/tmp/egk_test_gltf_XXXXXX";
    folder = given && *given ? given : mkdtemp(made) ? made : "/tmp";
  }
  return folder + "/" + name;
}

int setup(void** state) {
  auto* f = new Fixture;
  f->xyz.resize(3 * kPoints + 3);
  unsigned long long seed = 17;
  for (double& v : f->xyz) {
    seed ^= seed >> 12, seed ^= seed << 25, seed ^= seed >> 27;
    v = double((seed * 2685821657736338717ULL) >> 11) / 9007199254740992.0;
  }
  for (int a = 0; a < 3; ++a) f->xyz[3 * kPoints + a] = f->xyz[a];  // a twin of point 0: written once
  for (std::size_t i = 0; i <= kPoints; ++i)
    f->values.push_back(std::sin(4.0 * f->xyz[3 * i]) + f->xyz[3 * i + 1]);
  if (egk_context_create(&f->context) != EGK_OK ||
      egk_context_set_points(f->context, &f->xyz[0], &f->xyz[1], &f->xyz[2], kPoints + 1, 24,
                             EGK_ARRAY_BORROW) != EGK_OK ||
      egk_context_set_values(f->context, f->values.data(), kPoints + 1, 0, EGK_ARRAY_BORROW) != EGK_OK)
    return -1;
  egk_fit_options fit;
  egk_fit_options_default_v2(&fit);
  if (egk_fit(f->context, &fit, &f->ensemble) != EGK_OK) return -1;
  for (std::size_t i = 0; i < kPoints; ++i) {
    egk_kernel k;
    k.struct_size = sizeof k;
    if (egk_ensemble_get_kernel(f->ensemble, i, &k) != EGK_OK) return -1;
    f->kernels.push_back(k);
  }
  *state = f;
  return 0;
}

int teardown(void** state) {
  auto* f = static_cast<Fixture*>(*state);
  egk_ensemble_release(f->ensemble);
  egk_context_release(f->context);
  delete f;
  return 0;
}

tinygltf::Model load(const std::string& path) {
  tinygltf::Model model;
  tinygltf::TinyGLTF loader;
  std::string error, warning;
  const bool ok = loader.LoadBinaryFromFile(&model, &error, &warning, path);
  if (!ok) print_message("tinygltf: %s\n", error.c_str());
  assert_true(ok);
  return model;
}

// Pointer to accessor element 0 (tightly packed views only, as egk writes them).
template <class T>
const T* accessor_data(const tinygltf::Model& model, int index) {
  const tinygltf::Accessor& a = model.accessors[index];
  const tinygltf::BufferView& view = model.bufferViews[a.bufferView];
  assert_int_equal(view.byteStride, 0);
  return reinterpret_cast<const T*>(model.buffers[view.buffer].data.data() + view.byteOffset + a.byteOffset);
}

// (x - c)^T Q (x - c) of a glTF position, mapped back from (x, z, -y) to egk's (x, y, z).
double quadric_at(const egk_kernel& k, const float* g) {
  const double x[3] = {g[0], -g[2], g[1]};
  const double d[3] = {x[0] - k.center[0], x[1] - k.center[1], x[2] - k.center[2]};
  double q = 0.0;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) q += d[r] * k.quadric[3 * r + c] * d[c];
  return q;
}

// The merged file holds exactly `expected`, in order, each on its iso-surface; returns vertices per kernel.
std::size_t check_merged(const std::string& path, const std::vector<egk_kernel>& expected, int rings,
                         int segments, double level) {
  const tinygltf::Model model = load(path);
  assert_true(model.extensionsUsed.empty());
  assert_int_equal(model.meshes.size(), 1);
  assert_int_equal(model.meshes[0].primitives.size(), 1);
  const tinygltf::Primitive& primitive = model.meshes[0].primitives[0];
  const tinygltf::Accessor& position = model.accessors[primitive.attributes.at("POSITION")];
  assert_int_equal(position.componentType, TINYGLTF_COMPONENT_TYPE_FLOAT);
  assert_true(primitive.attributes.count("NORMAL") == 1);
  const std::size_t per = 2 + std::size_t(rings - 1) * segments,
                    triangles = 2 * std::size_t(segments) * (rings - 1);
  assert_int_equal(position.count, expected.size() * per);
  assert_int_equal(model.accessors[primitive.indices].count, expected.size() * triangles * 3);
  const float* p = accessor_data<float>(model, primitive.attributes.at("POSITION"));
  const double target = std::log(level) / std::log(0.25);
  double worst = 0.0;
  for (std::size_t n = 0; n < expected.size(); ++n)
    for (std::size_t v = 0; v < per; ++v)
      worst = std::max(worst, std::abs(quadric_at(expected[n], p + 3 * (n * per + v)) - target));
  print_message("%s: %zu ellipsoids x %zu vertices, largest |q - %.4f| at a vertex %.3g\n", path.c_str(),
                expected.size(), per, target, worst);
  assert_true(worst < 1e-4);
  return per;
}

void export_or_fail(egk_ensemble ensemble, const std::string& path, const egk_export_options& options) {
  const egk_status status = egk_export_file(ensemble, path.c_str(), &options);
  if (status != EGK_OK) print_message("export: %s\n", egk_last_error_message());
  assert_int_equal(status, EGK_OK);
}

void test_merged_default(void** state) {
  auto* f = static_cast<Fixture*>(*state);
  const std::string path = temp_path("kernels.glb");
  assert_int_equal(egk_export_file(f->ensemble, path.c_str(), nullptr), EGK_OK);
  const std::size_t per = check_merged(path, f->kernels, 6, 8, 0.25);
  assert_int_equal(per, 42);

  // COLOR_0: normalised unsigned bytes, linear; the lowest value gets viridis' first anchor (68, 1, 84),
  // the highest its last (253, 231, 37), both converted sRGB -> linear with gamma 2.2.
  const tinygltf::Model model = load(path);
  const tinygltf::Primitive& primitive = model.meshes[0].primitives[0];
  const tinygltf::Accessor& colour = model.accessors[primitive.attributes.at("COLOR_0")];
  assert_int_equal(colour.componentType, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE);
  assert_true(colour.normalized);
  assert_int_equal(colour.type, TINYGLTF_TYPE_VEC4);
  const auto* rgba = accessor_data<unsigned char>(model, primitive.attributes.at("COLOR_0"));
  const auto lowest =
      std::min_element(f->kernels.begin(), f->kernels.end(),
                       [](const egk_kernel& a, const egk_kernel& b) { return a.value < b.value; });
  const auto highest =
      std::max_element(f->kernels.begin(), f->kernels.end(),
                       [](const egk_kernel& a, const egk_kernel& b) { return a.value < b.value; });
  const double anchors[2][3] = {{68, 1, 84}, {253, 231, 37}};
  const std::size_t which[2] = {std::size_t(lowest - f->kernels.begin()),
                                std::size_t(highest - f->kernels.begin())};
  for (int e = 0; e < 2; ++e)
    for (int c = 0; c < 3; ++c) {
      const double expected = 255.0 * std::pow(anchors[e][c] / 255.0, 2.2);
      assert_true(std::abs(rgba[4 * which[e] * per + c] - expected) <= 0.51);
    }
}

void test_sphere_resolution_and_iso_level(void** state) {
  auto* f = static_cast<Fixture*>(*state);
  egk_export_options options;
  egk_export_options_default_v2(&options);
  options.sphere_rings = 4, options.sphere_segments = 5, options.iso_level = 0.5;
  const std::string path = temp_path("kernels_4x5.glb");
  export_or_fail(f->ensemble, path, options);
  assert_int_equal(check_merged(path, f->kernels, 4, 5, 0.5), 17);
}

void test_thinning(void** state) {
  auto* f = static_cast<Fixture*>(*state);
  egk_export_options options;
  egk_export_options_default_v2(&options);
  options.every = 3;
  options.value_min = -0.2, options.value_max = 1.1;
  for (int a = 0; a < 3; ++a) options.region_min[a] = 0.1, options.region_max[a] = 0.9;
  options.region_max[2] = HUGE_VAL;
  std::vector<egk_kernel> expected;  // brute force: every 3rd by index, then the value and box tests
  for (std::size_t n = 0; n < f->kernels.size(); n += 3) {
    const egk_kernel& k = f->kernels[n];
    const bool in_box = k.center[0] >= 0.1 && k.center[0] <= 0.9 && k.center[1] >= 0.1 &&
                        k.center[1] <= 0.9 && k.center[2] >= 0.1;
    if (in_box && k.value >= -0.2 && k.value <= 1.1) expected.push_back(k);
  }
  print_message("thinning keeps %zu of %zu kernels\n", expected.size(), f->kernels.size());
  assert_true(expected.size() > 5 && expected.size() < f->kernels.size() / 3);
  const std::string path = temp_path("kernels_thin.glb");
  export_or_fail(f->ensemble, path, options);
  check_merged(path, expected, 6, 8, 0.25);
}

// 3x3 row-major product and rotation matrix of a unit quaternion (x, y, z, w).
void rotation_of(const float* q, double r[9]) {
  const double x = q[0], y = q[1], z = q[2], w = q[3];
  const double m[9] = {1 - 2 * (y * y + z * z), 2 * (x * y - z * w),     2 * (x * z + y * w),
                       2 * (x * y + z * w),     1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
                       2 * (x * z - y * w),     2 * (y * z + x * w),     1 - 2 * (x * x + y * y)};
  std::memcpy(r, m, sizeof m);
}

void test_instancing(void** state) {
  auto* f = static_cast<Fixture*>(*state);
  egk_export_options options;
  egk_export_options_default_v2(&options);
  options.gltf_instancing = 1;
  const std::string path = temp_path("kernels_instancing.glb");
  export_or_fail(f->ensemble, path, options);
  const tinygltf::Model model = load(path);
  assert_true(std::find(model.extensionsUsed.begin(), model.extensionsUsed.end(),
                        "EXT_mesh_gpu_instancing") != model.extensionsUsed.end());
  assert_true(std::find(model.extensionsRequired.begin(), model.extensionsRequired.end(),
                        "EXT_mesh_gpu_instancing") != model.extensionsRequired.end());
  double lo = HUGE_VAL, hi = -HUGE_VAL;
  for (const egk_kernel& k : f->kernels) lo = std::min(lo, k.value), hi = std::max(hi, k.value);
  std::vector<int> drawn(f->kernels.size(), 0);
  double worst_shape = 0.0, worst_centre = 0.0;
  int instanced_nodes = 0;
  for (const tinygltf::Node& node : model.nodes) {
    const auto extension = node.extensions.find("EXT_mesh_gpu_instancing");
    if (extension == node.extensions.end()) continue;
    ++instanced_nodes;
    assert_true(node.mesh >= 0);
    // The unit sphere: every vertex at distance 1 from the origin.
    const tinygltf::Primitive& primitive = model.meshes[node.mesh].primitives[0];
    const tinygltf::Accessor& sphere = model.accessors[primitive.attributes.at("POSITION")];
    const float* u = accessor_data<float>(model, primitive.attributes.at("POSITION"));
    for (std::size_t v = 0; v < sphere.count; ++v)
      assert_true(std::abs(std::sqrt(u[3 * v] * u[3 * v] + u[3 * v + 1] * u[3 * v + 1] +
                                     u[3 * v + 2] * u[3 * v + 2]) -
                           1.0) < 1e-6);
    const tinygltf::Value& attributes = extension->second.Get("attributes");
    const int t = attributes.Get("TRANSLATION").GetNumberAsInt(),
              r = attributes.Get("ROTATION").GetNumberAsInt(), s = attributes.Get("SCALE").GetNumberAsInt();
    // The extension's rules: TRANSLATION and SCALE float VEC3, ROTATION float VEC4, equal counts.
    assert_int_equal(model.accessors[t].type, TINYGLTF_TYPE_VEC3);
    assert_int_equal(model.accessors[s].type, TINYGLTF_TYPE_VEC3);
    assert_int_equal(model.accessors[r].type, TINYGLTF_TYPE_VEC4);
    for (int a : {t, r, s}) assert_int_equal(model.accessors[a].componentType, TINYGLTF_COMPONENT_TYPE_FLOAT);
    const std::size_t count = model.accessors[t].count;
    assert_int_equal(model.accessors[r].count, count);
    assert_int_equal(model.accessors[s].count, count);
    int value_class = 0;
    assert_int_equal(std::sscanf(node.name.c_str(), "egk kernels, value class %d/16", &value_class), 1);
    const float *translation = accessor_data<float>(model, t), *rotation = accessor_data<float>(model, r),
                *scale = accessor_data<float>(model, s);
    for (std::size_t i = 0; i < count; ++i) {
      const float* q = rotation + 4 * i;
      assert_true(std::abs(std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]) - 1.0) < 1e-6);
      // The kernel: the one whose centre is nearest to the instance's translation, mapped back to egk.
      const double centre[3] = {translation[3 * i], -translation[3 * i + 2], translation[3 * i + 1]};
      std::size_t best = 0;
      double best_distance = HUGE_VAL;
      for (std::size_t n = 0; n < f->kernels.size(); ++n) {
        double d = 0.0;
        for (int a = 0; a < 3; ++a) d += std::pow(centre[a] - f->kernels[n].center[a], 2);
        if (d < best_distance) best_distance = d, best = n;
      }
      const egk_kernel& k = f->kernels[best];
      ++drawn[best];
      worst_centre = std::max(worst_centre, std::sqrt(best_distance));
      const double normalised = (k.value - lo) / (hi - lo);
      assert_true(normalised >= (value_class - 1) / 16.0 - 1e-12 && normalised <= value_class / 16.0 + 1e-12);
      // Instance matrix in glTF: A = R_q diag(S); in egk's frame M^T A with M (x, y, z) -> (x, z, -y).
      double rq[9], a_egk[9];
      rotation_of(q, rq);
      for (int col = 0; col < 3; ++col) {
        const double g[3] = {rq[col] * scale[3 * i + col], rq[3 + col] * scale[3 * i + col],
                             rq[6 + col] * scale[3 * i + col]};
        a_egk[col] = g[0], a_egk[3 + col] = -g[2], a_egk[6 + col] = g[1];
      }
      for (int row = 0; row < 3; ++row)
        for (int col = 0; col < 3; ++col) {
          double instance = 0.0, kernel = 0.0;  // A A^T against R diag(a^2) R^T
          for (int j = 0; j < 3; ++j) {
            instance += a_egk[3 * row + j] * a_egk[3 * col + j];
            kernel += k.rotation[3 * row + j] * k.axes[j] * k.axes[j] * k.rotation[3 * col + j];
          }
          worst_shape = std::max(worst_shape, std::abs(instance - kernel) / (k.axes[0] * k.axes[0]));
        }
    }
  }
  print_message("instancing: %d value-class nodes, centre error %.3g, shape error %.3g (relative to a^2)\n",
                instanced_nodes, worst_centre, worst_shape);
  assert_true(instanced_nodes >= 2 && instanced_nodes <= 16);
  for (int d : drawn) assert_int_equal(d, 1);  // every kernel exactly once (the twin not at all)
  assert_true(worst_centre < 1e-6);
  assert_true(worst_shape < 1e-5);
}

// KHR_gaussian_splatting's attribute semantics.
const char* const kRotation = "KHR_gaussian_splatting:ROTATION";
const char* const kScale = "KHR_gaussian_splatting:SCALE";
const char* const kOpacity = "KHR_gaussian_splatting:OPACITY";
const char* const kDc = "KHR_gaussian_splatting:SH_DEGREE_0_COEF_0";

bool listed(const std::vector<std::string>& names, const char* name) {
  return std::find(names.begin(), names.end(), name) != names.end();
}

// The accessor of a splat attribute, with the count, type and component type it must have.
const tinygltf::Accessor& splat_accessor(const tinygltf::Model& model, const tinygltf::Primitive& primitive,
                                         const char* semantic, std::size_t count, int type, int component,
                                         bool normalized) {
  assert_true(primitive.attributes.count(semantic) == 1);
  const tinygltf::Accessor& a = model.accessors[primitive.attributes.at(semantic)];
  assert_int_equal(a.count, count);
  assert_int_equal(a.type, type);
  assert_int_equal(a.componentType, component);
  assert_int_equal(a.normalized, normalized);
  return a;
}

double relative_error(double got, double expected) {
  return std::abs(got - expected) / std::max(std::abs(expected), 1e-300);
}

// The splat file holds exactly `expected`, in order, each kernel's Gaussian; lo..hi the colour range.
void check_splats(const std::string& path, const std::vector<egk_kernel>& expected, double lo, double hi) {
  const tinygltf::Model model = load(path);
  assert_true(listed(model.extensionsUsed, "KHR_gaussian_splatting"));
  assert_false(listed(model.extensionsRequired, "KHR_gaussian_splatting"));  // the point cloud fallback
  assert_int_equal(model.meshes.size(), 1);
  assert_int_equal(model.meshes[0].primitives.size(), 1);
  const tinygltf::Primitive& primitive = model.meshes[0].primitives[0];
  assert_int_equal(primitive.mode, TINYGLTF_MODE_POINTS);
  assert_int_equal(primitive.indices, -1);
  const auto extension = primitive.extensions.find("KHR_gaussian_splatting");
  assert_true(extension != primitive.extensions.end());
  assert_string_equal(extension->second.Get("kernel").Get<std::string>().c_str(), "ellipse");
  assert_string_equal(extension->second.Get("colorSpace").Get<std::string>().c_str(), "srgb_rec709_display");
  assert_int_equal(primitive.attributes.size(), 6);
  const std::size_t n = expected.size();
  const int f = TINYGLTF_COMPONENT_TYPE_FLOAT;
  const tinygltf::Accessor& position =
      splat_accessor(model, primitive, "POSITION", n, TINYGLTF_TYPE_VEC3, f, false);
  assert_int_equal(position.minValues.size(), 3);
  assert_int_equal(position.maxValues.size(), 3);
  splat_accessor(model, primitive, kRotation, n, TINYGLTF_TYPE_VEC4, f, false);
  splat_accessor(model, primitive, kScale, n, TINYGLTF_TYPE_VEC3, f, false);
  splat_accessor(model, primitive, kOpacity, n, TINYGLTF_TYPE_SCALAR, f, false);
  splat_accessor(model, primitive, kDc, n, TINYGLTF_TYPE_VEC3, f, false);
  splat_accessor(model, primitive, "COLOR_0", n, TINYGLTF_TYPE_VEC4, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE,
                 true);
  const float* p = accessor_data<float>(model, primitive.attributes.at("POSITION"));
  const float* q = accessor_data<float>(model, primitive.attributes.at(kRotation));
  const float* s = accessor_data<float>(model, primitive.attributes.at(kScale));
  const float* opacity = accessor_data<float>(model, primitive.attributes.at(kOpacity));
  const float* dc = accessor_data<float>(model, primitive.attributes.at(kDc));
  const auto* rgba = accessor_data<unsigned char>(model, primitive.attributes.at("COLOR_0"));
  const double ln4 = std::log(4.0), c0 = 0.5 / std::sqrt(M_PI);
  double worst_centre = 0, worst_unit = 0, worst_scale = 0, worst_covariance = 0, worst_opacity = 0,
         worst_dc = 0, worst_colour = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const egk_kernel& k = expected[i];
    // POSITION: glTF (x, z, -y) back to egk's (x, y, z).
    const double centre[3] = {p[3 * i], -p[3 * i + 2], p[3 * i + 1]};
    for (int a = 0; a < 3; ++a) worst_centre = std::max(worst_centre, std::abs(centre[a] - k.center[a]));
    const float* qi = q + 4 * i;
    worst_unit = std::max(
        worst_unit, std::abs(std::sqrt(qi[0] * qi[0] + qi[1] * qi[1] + qi[2] * qi[2] + qi[3] * qi[3]) - 1.0));
    for (int a = 0; a < 3; ++a)
      worst_scale = std::max(worst_scale, relative_error(s[3 * i + a], k.axes[a] / std::sqrt(2.0 * ln4)));
    // The extension's covariance C C^T, C = R(q) diag(s), mapped to egk's frame (M^T C), times the
    // kernel's inverse covariance 2 ln 4 Q: the identity.
    double rq[9], c_egk[9];
    rotation_of(qi, rq);
    for (int col = 0; col < 3; ++col) {
      const double g[3] = {rq[col] * s[3 * i + col], rq[3 + col] * s[3 * i + col],
                           rq[6 + col] * s[3 * i + col]};
      c_egk[col] = g[0], c_egk[3 + col] = -g[2], c_egk[6 + col] = g[1];
    }
    double sigma[9];
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) {
        sigma[3 * r + c] = 0.0;
        for (int j = 0; j < 3; ++j) sigma[3 * r + c] += c_egk[3 * r + j] * c_egk[3 * c + j];
      }
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) {
        double product = 0.0;
        for (int j = 0; j < 3; ++j) product += sigma[3 * r + j] * 2.0 * ln4 * k.quadric[3 * j + c];
        worst_covariance = std::max(worst_covariance, std::abs(product - (r == c ? 1.0 : 0.0)));
      }
    const double t = (k.value - lo) / (hi - lo);
    const double alpha = std::clamp(k.amplitude * (0.05 + 0.9 * t), 1e-4, 0.9999);
    worst_opacity = std::max(worst_opacity, std::abs(opacity[i] - alpha));
    double rgb[3];
    egk_viridis(t, rgb);
    for (int c = 0; c < 3; ++c) {
      worst_dc = std::max(worst_dc, std::abs(dc[3 * i + c] * c0 + 0.5 - rgb[c]));
      const double srgb = dc[3 * i + c] * c0 + 0.5;  // the fallback colour the extension defines
      const double linear = srgb <= 0.04045 ? srgb / 12.92 : std::pow((srgb + 0.055) / 1.055, 2.4);
      worst_colour = std::max(worst_colour, std::abs(rgba[4 * i + c] - 255.0 * linear));
    }
    worst_colour = std::max(worst_colour, std::abs(rgba[4 * i + 3] - 255.0 * opacity[i]));
  }
  print_message(
      "%s: %zu splats; centre %.3g, |q| - 1 %.3g, scale %.3g (relative), C C^T 2 ln4 Q - I %.3g, opacity "
      "%.3g, "
      "SH0 colour %.3g, COLOR_0 %.3g (of 255)\n",
      path.c_str(), n, worst_centre, worst_unit, worst_scale, worst_covariance, worst_opacity, worst_dc,
      worst_colour);
  assert_true(worst_centre < 1e-6);
  assert_true(worst_unit < 1e-6);
  assert_true(worst_scale < 1e-6);
  assert_true(worst_covariance < 1e-4);
  assert_true(worst_opacity < 1e-6);
  assert_true(worst_dc < 1e-6);
  assert_true(worst_colour <= 0.51);
}

void value_range(const std::vector<egk_kernel>& kernels, double& lo, double& hi) {
  lo = HUGE_VAL, hi = -HUGE_VAL;
  for (const egk_kernel& k : kernels) lo = std::min(lo, k.value), hi = std::max(hi, k.value);
}

void test_splats(void** state) {
  auto* f = static_cast<Fixture*>(*state);
  egk_export_options options;
  egk_export_options_default_v2(&options);
  assert_int_equal(options.gltf_splats, 0);  // meshes by default
  options.gltf_splats = 1;
  options.iso_level = 0.5, options.sphere_rings = 3;  // ignored by splats
  const std::string path = temp_path("kernels_splats.glb");
  export_or_fail(f->ensemble, path, options);
  double lo, hi;
  value_range(f->kernels, lo, hi);
  check_splats(path, f->kernels, lo, hi);

  // Thinning selects the splats as it selects the ellipsoids; colours keep the whole range.
  options.every = 2, options.value_max = 0.9;
  std::vector<egk_kernel> thinned;
  for (std::size_t n = 0; n < f->kernels.size(); n += 2)
    if (f->kernels[n].value <= 0.9) thinned.push_back(f->kernels[n]);
  assert_true(thinned.size() > 5 && thinned.size() < f->kernels.size() / 2);
  const std::string thin_path = temp_path("kernels_splats_thin.glb");
  export_or_fail(f->ensemble, thin_path, options);
  check_splats(thin_path, thinned, lo, hi);
}

// A caller built before gltf_splats was appended passes the shorter struct: the bytes after it are not
// read (here they ask for splats and would be refused as 7), and the glb holds meshes.
void test_struct_before_splats(void** state) {
  auto* f = static_cast<Fixture*>(*state);
  egk_export_options options;
  egk_export_options_default_v2(&options);
  options.struct_size = offsetof(egk_export_options, gltf_splats);
  options.gltf_splats = 7;
  const std::string path = temp_path("kernels_interim_struct.glb");
  export_or_fail(f->ensemble, path, options);
  check_merged(path, f->kernels, 6, 8, 0.25);
  options.struct_size = offsetof(egk_export_options, gltf_splats) + 4;  // no release had this size
  assert_int_equal(egk_export_file(f->ensemble, path.c_str(), &options), EGK_ERROR_STRUCT_SIZE);
}

void test_bad_options_leave_no_file(void** state) {
  auto* f = static_cast<Fixture*>(*state);
  const std::string path = temp_path("never_written.glb");
  std::remove(path.c_str());
  auto refused = [&](egk_export_options options, egk_status expected) {
    assert_int_equal(egk_export_file(f->ensemble, path.c_str(), &options), expected);
    print_message("refused: %s\n", egk_last_error_message());
    assert_true(std::fopen(path.c_str(), "rb") == nullptr);
  };
  egk_export_options o;
  egk_export_options_default_v2(&o);
  egk_export_options bad = o;
  bad.iso_level = 1.0;
  refused(bad, EGK_ERROR_INVALID_ARGUMENT);
  bad = o, bad.sphere_rings = 1;
  refused(bad, EGK_ERROR_INVALID_ARGUMENT);
  bad = o, bad.sphere_segments = 129;
  refused(bad, EGK_ERROR_INVALID_ARGUMENT);
  bad = o, bad.value_min = 2.0, bad.value_max = 1.0;
  refused(bad, EGK_ERROR_INVALID_ARGUMENT);
  bad = o, bad.region_min[1] = NAN;
  refused(bad, EGK_ERROR_INVALID_ARGUMENT);
  bad = o, bad.gltf_instancing = 2;
  refused(bad, EGK_ERROR_INVALID_ARGUMENT);
  bad = o, bad.gltf_splats = 2;
  refused(bad, EGK_ERROR_INVALID_ARGUMENT);
  bad = o, bad.gltf_splats = 1, bad.gltf_instancing = 1;
  refused(bad, EGK_ERROR_INVALID_ARGUMENT);
  bad = o, bad.value_min = 100.0, bad.value_max = 200.0;  // valid, but selects nothing
  refused(bad, EGK_ERROR_INVALID_ARGUMENT);
  bad = o, bad.struct_size = sizeof(egk_export_options) + 8;  // (- 8 is the size before gltf_splats)
  refused(bad, EGK_ERROR_STRUCT_SIZE);
}

}  // namespace

int main() {
  const struct CMUnitTest tests[] = {cmocka_unit_test(test_merged_default),
                                     cmocka_unit_test(test_sphere_resolution_and_iso_level),
                                     cmocka_unit_test(test_thinning),
                                     cmocka_unit_test(test_instancing),
                                     cmocka_unit_test(test_splats),
                                     cmocka_unit_test(test_struct_before_splats),
                                     cmocka_unit_test(test_bad_options_leave_no_file)};
  return cmocka_run_group_tests(tests, setup, teardown);
}
