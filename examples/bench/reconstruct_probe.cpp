// Reconstruction accuracy of the ensemble (impl/reconstruct.hpp) against piecewise-linear interpolation.
//
//   reconstruct_probe DATA_DIR [--threads N] [--samples N] [--study] [--dataset bluntfin|comb]
//
// Reads the paper's datasets through the C API (egk_read_file), fits and refines them as
// `egk eval --refine --ghosts` does (default fit options, cells topology, ghosts on, default refinement),
// replaces the values by an analytic field of the position normalised to the kernel centres' box
// (wave = sin(2 pi (u + v/2)) cos(pi w), blob = exp(-|u - 1/2|^2 / (2 0.08^2))), and reports the RMS and
// max error at points drawn uniformly by volume inside the fit's tetrahedra (fixed seed) for several
// reconstructions and for linear interpolation in the tetrahedron each point was drawn from.
#include <egk/egk.h>

#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include "reconstruct.hpp"
#include "triangulation.hpp"

using namespace egk;

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// CPU seconds of the whole process (every thread): on a loaded machine a steadier measure of the work.
double cpu_seconds() {
  timespec t;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return double(t.tv_sec) + 1e-9 * double(t.tv_nsec);
}

struct Options {
  std::string data_dir;
  unsigned threads = 2;
  std::size_t samples = 100000;
  bool study = false;
  bool timing = false;
  std::string only;
};

struct Box {
  Vec3 lo, hi;
  Vec3 normalised(const Vec3& x) const { return (x - lo).cwiseQuotient((hi - lo).cwiseMax(1e-300)); }
};

using Field = std::function<double(const Vec3&)>;

Field wave_field(const Box& box) {
  return [box](const Vec3& x) {
    const Vec3 u = box.normalised(x);
    return std::sin(2.0 * M_PI * (u[0] + 0.5 * u[1])) * std::cos(M_PI * u[2]);
  };
}

Field blob_field(const Box& box, const Vec3& centre, double sigma) {
  return [box, centre, sigma](const Vec3& x) {
    return std::exp(-(box.normalised(x) - centre).squaredNorm() / (2.0 * sigma * sigma));
  };
}

// An ensemble of the C API with its mesh rebuilt in the core: the structured grid's hexahedra split into
// 5 tetrahedra over the representative indices, as the fit's `cells` topology does.
struct Fitted {
  std::vector<Kernel> kernels;
  std::vector<Tet> tets;
  std::vector<Index> representative;
  double seconds_fit = 0.0, seconds_refine = 0.0;
  double cpu_fit = 0.0, cpu_refine = 0.0;
};

bool check(egk_status status, const char* what) {
  if (status == EGK_OK) return true;
  std::fprintf(stderr, "reconstruct_probe: %s: %s\n", what, egk_last_error_message());
  return false;
}

// The grid dimensions of a PLOT3D xyz file (big-endian int32 nx, ny, nz).
bool plot3d_dims(const std::string& path, std::size_t dims[3]) {
  std::ifstream in(path, std::ios::binary);
  unsigned char bytes[12];
  if (!in.read(reinterpret_cast<char*>(bytes), 12)) return false;
  for (int a = 0; a < 3; ++a)
    dims[a] = (std::size_t(bytes[4 * a]) << 24) | (std::size_t(bytes[4 * a + 1]) << 16) |
              (std::size_t(bytes[4 * a + 2]) << 8) | std::size_t(bytes[4 * a + 3]);
  return true;
}

Kernel core_kernel(const egk_kernel& k) {
  Kernel kernel;
  for (int r = 0; r < 3; ++r) {
    kernel.center[r] = k.center[r];
    kernel.axes[r] = k.axes[r];
    for (int c = 0; c < 3; ++c) kernel.rotation(r, c) = k.rotation[3 * r + c];
  }
  kernel.value = k.value;
  kernel.amplitude = k.amplitude;
  kernel.flags = k.flags;
  return kernel;
}

bool fit_dataset(const std::string& xyz, const std::string& q, egk_method method, unsigned threads,
                 Fitted& out) {
  egk_context context = nullptr;
  if (!check(egk_context_create(&context), "context")) return false;
  egk_read_options read;
  egk_read_options_default(&read);
  read.aux_path = q.c_str();
  bool ok = check(egk_read_file(context, xyz.c_str(), &read), "read");
  egk_fit_options fit;
  egk_fit_options_default(&fit);
  fit.method = method;
  fit.threads = threads;
  fit.ghosts = 1;
  egk_ensemble ensemble = nullptr;
  const double cpu_start = cpu_seconds();
  ok = ok && check(egk_fit(context, &fit, &ensemble), "fit");
  out.cpu_fit = cpu_seconds() - cpu_start;
  egk_refine_options refine;
  egk_refine_options_default(&refine);
  refine.threads = threads;
  const auto refine_start = Clock::now();
  ok = ok && check(egk_ensemble_refine(ensemble, &refine, nullptr), "refine");
  out.seconds_refine = seconds_since(refine_start);
  out.cpu_refine = cpu_seconds() - cpu_start - out.cpu_fit;
  egk_fit_stats stats;
  stats.struct_size = sizeof stats;
  std::size_t count = 0;
  ok = ok && check(egk_ensemble_get_stats(ensemble, &stats), "stats") &&
       check(egk_ensemble_count(ensemble, &count), "count");
  out.seconds_fit = stats.seconds_total;
  out.kernels.resize(count);
  for (std::size_t i = 0; ok && i < count; ++i) {
    egk_kernel k;
    k.struct_size = sizeof k;
    ok = check(egk_ensemble_get_kernel(ensemble, i, &k), "kernel");
    out.kernels[i] = core_kernel(k);
  }
  std::size_t dims[3];
  if (ok && (!plot3d_dims(xyz, dims) || dims[0] * dims[1] * dims[2] != count)) {
    std::fprintf(stderr, "reconstruct_probe: %s: grid dimensions do not match the points\n", xyz.c_str());
    ok = false;
  }
  if (ok) {
    std::vector<Vec3> points(count);
    for (std::size_t i = 0; i < count; ++i) points[i] = out.kernels[i].center;
    const UniquePoints unique = find_unique_points(points);
    out.representative = unique.representative;
    out.tets = structured_tetrahedra(dims[0], dims[1], dims[2]);
    map_to_representatives(unique, out.tets);
    if (out.tets.size() != stats.tetrahedra || stats.topology != EGK_TOPOLOGY_CELLS) {
      std::fprintf(stderr, "reconstruct_probe: the fit's mesh is not the grid's cells\n");
      ok = false;
    }
  }
  egk_ensemble_release(ensemble);
  egk_context_release(context);
  return ok;
}

// Points uniform by volume inside the tetrahedra, with the tetrahedron each came from.
struct Samples {
  std::vector<Vec3> points;
  std::vector<std::size_t> tet;
  std::vector<Vec3> barycentric;  // weights of vertices 1..3 (vertex 0: 1 - sum)
};

struct Random {  // splitmix64: the same numbers on every platform
  std::uint64_t state;
  double uniform() {
    std::uint64_t z = (state += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    z ^= z >> 31;
    return double(z >> 11) * 0x1.0p-53;
  }
};

Samples sample_tetrahedra(const std::vector<Kernel>& kernels, const std::vector<Tet>& tets, std::size_t count,
                          std::uint64_t seed) {
  std::vector<double> cumulative(tets.size());
  double total = 0.0;
  for (std::size_t t = 0; t < tets.size(); ++t) {
    const Vec3& p0 = kernels[tets[t][0]].center;
    const Vec3 a = kernels[tets[t][1]].center - p0, b = kernels[tets[t][2]].center - p0,
               c = kernels[tets[t][3]].center - p0;
    const double volume = std::abs(a.dot(b.cross(c))) / 6.0;
    total += volume > 1e-12 * a.norm() * b.norm() * c.norm() ? volume : 0.0;
    cumulative[t] = total;
  }
  Samples samples;
  Random random{seed};
  for (std::size_t i = 0; i < count; ++i) {
    const double pick = random.uniform() * total;
    const std::size_t t =
        std::size_t(std::upper_bound(cumulative.begin(), cumulative.end(), pick) - cumulative.begin());
    const std::size_t tet = std::min(t, tets.size() - 1);
    // Uniform in the tetrahedron: fold the unit cube onto the corner simplex (Rocchini & Cignoni 2000).
    double s = random.uniform(), u = random.uniform(), v = random.uniform();
    if (s + u > 1.0) s = 1.0 - s, u = 1.0 - u;
    if (u + v > 1.0) {
      const double keep = v;
      v = 1.0 - s - u;
      u = 1.0 - keep;
    } else if (s + u + v > 1.0) {
      const double keep = v;
      v = s + u + v - 1.0;
      s = 1.0 - u - keep;
    }
    const Vec3 weights(s, u, v);
    const Tet& corners = tets[tet];
    const Vec3& p0 = kernels[corners[0]].center;
    Vec3 x = p0;
    for (int j = 0; j < 3; ++j) x += weights[j] * (kernels[corners[j + 1]].center - p0);
    samples.points.push_back(x);
    samples.tet.push_back(tet);
    samples.barycentric.push_back(weights);
  }
  return samples;
}

struct Errors {
  double rms = 0.0, max = 0.0, above = 0.0, below = 0.0;  // over/undershoot beyond the data's range
};

Errors errors_of(const std::vector<double>& got, const std::vector<double>& exact, double data_lo,
                 double data_hi) {
  Errors e;
  for (std::size_t i = 0; i < got.size(); ++i) {
    const double d = got[i] - exact[i];
    e.rms += d * d;
    e.max = std::max(e.max, std::abs(d));
    e.above = std::max(e.above, got[i] - data_hi);
    e.below = std::max(e.below, data_lo - got[i]);
  }
  e.rms = std::sqrt(e.rms / double(got.size()));
  return e;
}

struct Case {
  const Fitted* fitted;
  std::vector<Kernel> kernels;  // with the field's values
  Samples samples;
  std::vector<double> exact, linear;
  double data_lo = 0.0, data_hi = 0.0;
};

Case make_case(const Fitted& fitted, const Field& field, const Samples& samples) {
  Case c;
  c.fitted = &fitted;
  c.kernels = fitted.kernels;
  c.data_lo = HUGE_VAL, c.data_hi = -HUGE_VAL;
  for (Kernel& k : c.kernels) {
    k.value = field(k.center);
    c.data_lo = std::min(c.data_lo, k.value);
    c.data_hi = std::max(c.data_hi, k.value);
  }
  c.samples = samples;
  for (std::size_t i = 0; i < samples.points.size(); ++i) {
    c.exact.push_back(field(samples.points[i]));
    const Tet& t = fitted.tets[samples.tet[i]];
    const Vec3& b = samples.barycentric[i];
    c.linear.push_back((1.0 - b.sum()) * c.kernels[t[0]].value + b[0] * c.kernels[t[1]].value +
                       b[1] * c.kernels[t[2]].value + b[2] * c.kernels[t[3]].value);
  }
  return c;
}

void print_row(const std::string& dataset, const std::string& field, const std::string& name, const Errors& e,
               const Errors& linear, double range, double setup, const ReconstructStats* stats) {
  std::printf("| %s | %s | %s | %.4g | %.4g | %.2f | %.2f | %.1f %% | %.1f %% |", dataset.c_str(),
              field.c_str(), name.c_str(), e.rms, e.max, e.rms / linear.rms, e.max / linear.max,
              100.0 * e.above / range, 100.0 * e.below / range);
  if (stats)
    std::printf(" %.3f (%.2f + %.2f + %.2f) | %d | %.3g -> %.3g | %zu | %zu |\n", setup,
                stats->seconds_gradients, stats->seconds_weights, stats->seconds_coefficients, stats->sweeps,
                stats->residual_before, stats->residual_after, stats->limited, stats->clamped);
  else
    std::printf(" | | | | |\n");
  std::fflush(stdout);
}

Errors run(const Case& c, const ReconstructSettings& settings, const std::string& dataset,
           const std::string& field, const std::string& name, const Errors& linear, unsigned threads) {
  const auto start = Clock::now();
  const Reconstruction r =
      prepare_reconstruction(c.kernels, c.fitted->tets, c.fitted->representative, settings);
  const double setup = seconds_since(start);
  std::vector<double> got;
  reconstruct_points(r, c.samples.points, got, nullptr, threads);
  const Errors e = errors_of(got, c.exact, c.data_lo, c.data_hi);
  print_row(dataset, field, name, e, linear, c.data_hi - c.data_lo, setup, &r.stats);
  return e;
}

ReconstructSettings named(const std::string& name, unsigned threads) {
  ReconstructSettings s;
  s.threads = threads;
  if (name == "normalised sum") {
    s.gradients = false, s.solver = CoefficientSolver::None, s.limiter = Limiter::None;
  } else if (name == "gradients") {
    s.solver = CoefficientSolver::None, s.limiter = Limiter::None;
  } else if (name == "gradients + sweeps, no limiter") {
    s.limiter = Limiter::None;
  } else if (name == "default + vertex limiter 0.5") {
    s.limiter = Limiter::Vertex, s.vertex_margin = 0.5;
  } else if (name == "gradients + sweeps + support limiter") {
    s.limiter = Limiter::Support;
  }
  return s;
}

// The set-up (prepare_reconstruction with the defaults) on 1 and 2 threads, best of 5, and the
// evaluation rate at the sample points.
void time_setup(const Case& c, const Fitted& fitted, const std::string& dataset) {
  for (unsigned threads : {1u, 2u}) {
    ReconstructSettings s;
    s.threads = threads;
    double best = HUGE_VAL, evaluate = HUGE_VAL, cpu = HUGE_VAL;
    ReconstructStats stats;
    for (int repeat = 0; repeat < 5; ++repeat) {
      const auto start = Clock::now();
      const double cpu_start = cpu_seconds();
      const Reconstruction r = prepare_reconstruction(c.kernels, c.fitted->tets, c.fitted->representative, s);
      const double seconds = seconds_since(start);
      cpu = std::min(cpu, cpu_seconds() - cpu_start);
      if (seconds < best) best = seconds, stats = r.stats;
      std::vector<double> got;
      const auto evaluate_start = Clock::now();
      reconstruct_points(r, c.samples.points, got, nullptr, threads);
      evaluate = std::min(evaluate, seconds_since(evaluate_start));
      if (repeat == 0 &&
          threads == 1) {  // how selective the tree is: boxes containing a point, kernels reaching it
        double boxes = 0.0, hits = 0.0;
        for (const Vec3& x : c.samples.points)
          r.tree.for_each_containing(x, [&](std::uint32_t t) {
            const Vec3 d = x - r.terms[t].center;
            boxes += 1.0;
            hits += d.dot(r.terms[t].quadric * d) <= r.q_max ? 1.0 : 0.0;
          });
        std::printf("%s: per sample point %.1f boxes, %.1f kernels within the cutoff; %zu tree nodes\n",
                    dataset.c_str(), boxes / double(c.samples.points.size()),
                    hits / double(c.samples.points.size()), r.tree.nodes.size());
      }
    }
    std::printf(
        "%s, %u threads: fit %.3f s (CPU %.3f s), refine %.3f s (CPU %.3f s); set-up %.3f s (CPU %.3f s; "
        "gradients %.3f, terms + Phi %.3f, solve + limiter %.3f), %d sweeps; %zu points evaluated in %.3f "
        "s\n",
        dataset.c_str(), threads, fitted.seconds_fit, fitted.cpu_fit, fitted.seconds_refine,
        fitted.cpu_refine, best, cpu, stats.seconds_gradients, stats.seconds_weights,
        stats.seconds_coefficients, stats.sweeps, c.samples.points.size(), evaluate);
  }
}

int probe(const Options& options) {
  struct Dataset {
    std::string name, xyz, q;
  };
  const std::vector<Dataset> datasets = {{"bluntfin", "bluntfinxyz.bin", "bluntfinq.bin"},
                                         {"comb", "combxyz.bin", "combq.bin"}};
  std::printf(
      "| dataset | field | reconstruction | RMS | max | RMS / linear | max / linear | above max | below min "
      "| "
      "set-up s | sweeps | residual | limited | clamped "
      "|\n|---|---|---|---|---|---|---|---|---|---|---|---|---|"
      "---|\n");
  for (const Dataset& d : datasets) {
    if (!options.only.empty() && options.only != d.name) continue;
    const std::string xyz = options.data_dir + "/" + d.xyz, q = options.data_dir + "/" + d.q;
    Fitted lm;
    if (!fit_dataset(xyz, q, EGK_METHOD_LM, options.threads, lm)) return 1;
    std::fprintf(stderr, "%s: fit %.3f s, refine %.3f s\n", d.name.c_str(), lm.seconds_fit,
                 lm.seconds_refine);
    Box box{lm.kernels[0].center, lm.kernels[0].center};
    for (const Kernel& k : lm.kernels) box.lo = box.lo.cwiseMin(k.center), box.hi = box.hi.cwiseMax(k.center);
    const Samples samples = sample_tetrahedra(lm.kernels, lm.tets, options.samples, 20240601);
    // The blob is centred on the data point nearest the box centre (so the data reach its peak), and, as
    // a second case, on the box centre itself.
    Vec3 nearest = lm.kernels[0].center;
    for (const Kernel& k : lm.kernels)
      if ((box.normalised(k.center) - Vec3::Constant(0.5)).norm() <
          (box.normalised(nearest) - Vec3::Constant(0.5)).norm())
        nearest = k.center;
    const Vec3 blob_centre = box.normalised(nearest);
    std::fprintf(stderr, "%s: blob centre u = (%.4f, %.4f, %.4f)\n", d.name.c_str(), blob_centre[0],
                 blob_centre[1], blob_centre[2]);
    const std::vector<std::pair<std::string, Field>> fields = {
        {"wave", wave_field(box)},
        {"blob", blob_field(box, blob_centre, 0.08)},
        {"blob@box", blob_field(box, Vec3::Constant(0.5), 0.08)}};
    if (options.timing) {
      time_setup(make_case(lm, fields[0].second, samples), lm, d.name);
      continue;
    }
    for (const auto& [field_name, field] : fields) {
      const Case c = make_case(lm, field, samples);
      const Errors linear = errors_of(c.linear, c.exact, c.data_lo, c.data_hi);
      print_row(d.name, field_name, "linear", linear, linear, c.data_hi - c.data_lo, 0.0, nullptr);
      for (const char* name : {"normalised sum", "gradients", "gradients + sweeps, no limiter",
                               "default (gradients + sweeps + clamp)", "default + vertex limiter 0.5",
                               "gradients + sweeps + support limiter"})
        run(c, named(name, options.threads), d.name, field_name, std::string("LM ") + name, linear,
            options.threads);
      if (!options.study) continue;
      for (int sweeps : {1, 3, 5, 10, 30}) {
        ReconstructSettings s = named("", options.threads);
        s.max_sweeps = sweeps;
        s.sweep_stall = 1.0;
        run(c, s, d.name, field_name, "LM sweeps " + std::to_string(sweeps) + " (no stall rule)", linear,
            options.threads);
      }
      for (double stall : {0.5, 0.9}) {
        ReconstructSettings s = named("", options.threads);
        s.max_sweeps = 30;
        s.sweep_stall = stall;
        run(c, s, d.name, field_name, "LM sweeps <= 30, stall " + std::to_string(stall).substr(0, 3), linear,
            options.threads);
      }
      {
        ReconstructSettings s = named("", options.threads);
        s.solver = CoefficientSolver::BiCgStab;
        run(c, s, d.name, field_name, "LM BiCGSTAB + bounds", linear, options.threads);
      }
      for (double lambda : {1e-3, 1e-2, 1e-1}) {
        ReconstructSettings s = named("", options.threads);
        s.solver = CoefficientSolver::Tikhonov;
        s.tikhonov = lambda;
        char label[64];
        std::snprintf(label, sizeof label, "LM Tikhonov %g", lambda);
        run(c, s, d.name, field_name, label, linear, options.threads);
      }
      for (double margin : {0.0, 0.25, 1.0, 1e9}) {
        ReconstructSettings s = named("", options.threads);
        s.coefficient_margin = margin;
        char label[64];
        std::snprintf(label, sizeof label, "LM coefficient margin %g", margin);
        run(c, s, d.name, field_name, label, linear, options.threads);
      }
      const std::vector<std::pair<std::string, std::pair<Limiter, double>>> limiters = {
          {"vertex 0", {Limiter::Vertex, 0.0}},
          {"vertex 0.5", {Limiter::Vertex, 0.5}},
          {"vertex 1", {Limiter::Vertex, 1.0}},
          {"support", {Limiter::Support, 0.0}}};
      for (const auto& [limiter_name, limiter] : limiters) {
        ReconstructSettings s = named("", options.threads);
        s.limiter = limiter.first;
        s.vertex_margin = limiter.second;
        run(c, s, d.name, field_name, "LM sweeps + limiter " + limiter_name, linear, options.threads);
        s.solver = CoefficientSolver::None;
        run(c, s, d.name, field_name, "LM gradients + limiter " + limiter_name, linear, options.threads);
      }
    }
    const std::vector<std::pair<std::string, egk_method>> methods = {
        {"isotropic", EGK_METHOD_ISOTROPIC}, {"PCA", EGK_METHOD_PCA}, {"PRAXIS", EGK_METHOD_PRAXIS}};
    for (const auto& [method_name, method] : methods) {
      Fitted other;
      if (!fit_dataset(xyz, q, method, options.threads, other)) return 1;
      std::fprintf(stderr, "%s %s: fit %.3f s, refine %.3f s\n", d.name.c_str(), method_name.c_str(),
                   other.seconds_fit, other.seconds_refine);
      for (const auto& [field_name, field] : fields) {
        const Case c = make_case(other, field, samples);
        const Errors linear = errors_of(c.linear, c.exact, c.data_lo, c.data_hi);
        run(c, named("normalised sum", options.threads), d.name, field_name, method_name + " normalised sum",
            linear, options.threads);
        run(c, named("", options.threads), d.name, field_name, method_name + " default", linear,
            options.threads);
      }
    }
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  Options options;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--threads" && i + 1 < argc)
      options.threads = unsigned(std::atoi(argv[++i]));
    else if (arg == "--samples" && i + 1 < argc)
      options.samples = std::size_t(std::atol(argv[++i]));
    else if (arg == "--study")
      options.study = true;
    else if (arg == "--timing")
      options.timing = true;
    else if (arg == "--dataset" && i + 1 < argc)
      options.only = argv[++i];
    else if (options.data_dir.empty() && arg[0] != '-')
      options.data_dir = arg;
    else {
      std::fprintf(stderr,
                   "usage: reconstruct_probe DATA_DIR [--threads N] [--samples N] [--study] "
                   "[--dataset bluntfin|comb]\n");
      return 2;
    }
  }
  if (options.data_dir.empty() || options.threads < 1) {
    std::fprintf(stderr, "usage: reconstruct_probe DATA_DIR [--threads N] [--samples N] [--study]\n");
    return 2;
  }
  return probe(options);
}
