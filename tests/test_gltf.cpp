// The glTF exporter decoded with tinygltf.
// Merged layout: every ellipsoid's vertices lie on its kernel's iso-surface, (x - c)^T Q (x - c) = q_level
// with q_level = ln(level) / ln(0.25) (1 for the default 0.25); vertex and triangle counts follow the UV
// sphere's resolution; COLOR_0 is normalised unsigned bytes, the viridis ends at the value extremes.
// Instancing layout: EXT_mesh_gpu_instancing's accessors have the types the extension prescribes, and each
// instance's T R S maps the unit sphere onto its kernel's ellipsoid: (M R_q S)(M R_q S)^T = R diag(a^2) R^T
// in egk's frame (M = the +Y-up axis change), translation = centre, each kernel drawn once, in the node of
// its value class. Thinning (every, value range, region) selects exactly the kernels a brute-force filter
// selects. Bad options are refused and leave no file.
#include <tiny_gltf.h>

#include <algorithm>
#include <cmath>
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
  bad = o, bad.value_min = 100.0, bad.value_max = 200.0;  // valid, but selects nothing
  refused(bad, EGK_ERROR_INVALID_ARGUMENT);
  bad = o, bad.struct_size = sizeof(egk_export_options) - 8;
  refused(bad, EGK_ERROR_STRUCT_SIZE);
}

}  // namespace

int main() {
  const struct CMUnitTest tests[] = {cmocka_unit_test(test_merged_default),
                                     cmocka_unit_test(test_sphere_resolution_and_iso_level),
                                     cmocka_unit_test(test_thinning), cmocka_unit_test(test_instancing),
                                     cmocka_unit_test(test_bad_options_leave_no_file)};
  return cmocka_run_group_tests(tests, setup, teardown);
}
