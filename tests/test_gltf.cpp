// The glTF exporter decoded with tinygltf: one merged mesh; every ellipsoid's vertices lie on its
// kernel's fitted ellipsoid, (x - c)^T Q (x - c) = 1.
#include <tiny_gltf.h>

#include <cmath>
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

void test_glb_ellipsoids(void**) {
  const std::size_t count = 200;
  std::vector<double> xyz(3 * count + 3);
  unsigned long long seed = 17;
  for (double& v : xyz) {
    seed ^= seed >> 12, seed ^= seed << 25, seed ^= seed >> 27;
    v = double((seed * 2685821657736338717ULL) >> 11) / 9007199254740992.0;
  }
  for (int a = 0; a < 3; ++a) xyz[3 * count + a] = xyz[a];  // a twin of point 0: written once
  egk_context context = nullptr;
  assert_int_equal(egk_context_create(&context), EGK_OK);
  assert_int_equal(
      egk_context_set_points(context, &xyz[0], &xyz[1], &xyz[2], count + 1, 24, EGK_ARRAY_BORROW), EGK_OK);
  egk_fit_options fit;
  egk_fit_options_default(&fit);
  egk_ensemble ensemble = nullptr;
  assert_int_equal(egk_fit(context, &fit, &ensemble), EGK_OK);
  const char* tmp = std::getenv("EGK_TEST_TMP");
  const std::string path = std::string(tmp ? tmp : ".") + "/kernels.glb";
  assert_int_equal(egk_export_file(ensemble, path.c_str(), nullptr), EGK_OK);

  tinygltf::Model model;
  tinygltf::TinyGLTF loader;
  std::string error, warning;
  assert_true(loader.LoadBinaryFromFile(&model, &error, &warning, path));
  assert_true(error.empty());
  assert_int_equal(model.meshes.size(), 1);
  assert_int_equal(model.meshes[0].primitives.size(), 1);
  const tinygltf::Primitive& primitive = model.meshes[0].primitives[0];
  const tinygltf::Accessor& position = model.accessors[primitive.attributes.at("POSITION")];
  assert_int_equal(position.componentType, TINYGLTF_COMPONENT_TYPE_FLOAT);
  assert_true(primitive.attributes.count("COLOR_0") == 1 && primitive.attributes.count("NORMAL") == 1);
  const std::size_t per = 42;
  assert_int_equal(position.count, count * per);
  assert_int_equal(model.accessors[primitive.indices].count, count * 80 * 3);
  const tinygltf::BufferView& view = model.bufferViews[position.bufferView];
  const float* p = reinterpret_cast<const float*>(model.buffers[view.buffer].data.data() + view.byteOffset +
                                                  position.byteOffset);
  double worst = 0.0;
  for (std::size_t n = 0; n < count; ++n) {
    egk_kernel k;
    k.struct_size = sizeof k;
    assert_int_equal(egk_ensemble_get_kernel(ensemble, n, &k), EGK_OK);
    for (std::size_t v = 0; v < per; ++v) {
      const float* g = p + 3 * (n * per + v);
      const double x[3] = {g[0], -g[2], g[1]};  // glTF (x, z, -y) back to egk's (x, y, z)
      const double d[3] = {x[0] - k.center[0], x[1] - k.center[1], x[2] - k.center[2]};
      double q = 0.0;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) q += d[r] * k.quadric[3 * r + c] * d[c];
      worst = std::max(worst, std::abs(q - 1.0));
    }
  }
  print_message("glTF: %zu ellipsoids, largest |q - 1| at a vertex %.3g\n", count, worst);
  assert_true(worst < 1e-4);
  egk_ensemble_release(ensemble);
  egk_context_release(context);
}

}  // namespace

int main() {
  const struct CMUnitTest tests[] = {cmocka_unit_test(test_glb_ellipsoids)};
  return cmocka_run_group_tests(tests, nullptr, nullptr);
}
