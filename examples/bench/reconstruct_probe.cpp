// Reconstruction accuracy of the ensemble (impl/reconstruct.hpp) against piecewise-linear interpolation.
//
//   reconstruct_probe DATA_DIR [--threads N] [--samples N] [--study] [--timing] [--explore]
//                     [--dataset bluntfin|comb]
//
// Reads the paper's datasets through the C API (egk_read_file), fits and refines them as
// `egk eval --refine --ghosts` does (default fit options, cells topology, ghosts on, default refinement),
// replaces the values by an analytic field of the position normalised to the kernel centres' box
// (wave = sin(2 pi (u + v/2)) cos(pi w), blob = exp(-|u - 1/2|^2 / (2 0.08^2))), and reports the RMS and
// max error at points drawn uniformly by volume inside the fit's tetrahedra (fixed seed) for several
// reconstructions and for linear interpolation in the tetrahedron each point was drawn from.
//
// Then the shape study, on the same points: the default reconstruction for the kernel shapes of every
// method (isotropic, PCA, LM with the default energy, LM with the paper's energy, PRAXIS; each refined,
// ghosts on), of the reconstruction objective (minimize.hpp refit_for_reconstruction after a PCA fit) and of
// the PCA shapes scaled by 0.85 and 1.15, as a table with each fit's seconds (the last table printed).
//
// --explore: the experiments behind that objective, on another seed's points (EGK_EXPLORE = any of
// scale, metric, aniso, oracle, adapt, defect; EGK_PENALTIES = comma list for defect; EGK_DEFECT=1 adds the
// defect measure to each row).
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

#include "ghosts.hpp"
#include "guides.hpp"
#include "minimize.hpp"
#include "pipeline.hpp"
#include "reconstruct.hpp"
#include "sampling.hpp"
#include "refine.hpp"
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
  bool explore = false;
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
  double seconds_shape = 0.0;  // the kernel shapes alone (guides, PCA, minimisation): stats.seconds_fit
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
                 Fitted& out, egk_energy energy = EGK_ENERGY_DEFAULT) {
  egk_context context = nullptr;
  if (!check(egk_context_create(&context), "context")) return false;
  egk_read_options read;
  egk_read_options_default(&read);
  read.aux_path = q.c_str();
  bool ok = check(egk_read_file(context, xyz.c_str(), &read), "read");
  egk_fit_options fit;
  egk_fit_options_default_v2(&fit);
  fit.method = method;
  fit.energy = energy;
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
  out.seconds_shape = stats.seconds_fit;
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

// Points uniform by volume inside the tetrahedra (impl/sampling, as egk_ensemble_cell_points), with the
// tetrahedron each came from and its barycentric weights there.
using Samples = CellSamples;

Samples sample_tetrahedra(const Fitted& fitted, std::size_t count, std::uint64_t seed) {
  FitResult mesh;
  mesh.kernels = fitted.kernels;
  mesh.tets = fitted.tets;
  return sample_cells(mesh, count, seed);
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

// ---- Exploration of kernel shapes under (R1) (--explore): variants of the PCA kernels, refined again. ----

Fitted from_result(const FitResult& r) {
  Fitted f;
  f.kernels = r.kernels;
  f.tets = r.tets;
  f.representative = r.representative;
  f.seconds_fit = r.stats.seconds_fit;
  return f;
}

std::vector<char> skip_mask(const std::vector<Kernel>& kernels) {
  std::vector<char> skip(kernels.size());
  for (std::size_t i = 0; i < kernels.size(); ++i)
    skip[i] = (kernels[i].flags & (kFlagDuplicate | kFlagGhostPoint)) != 0;
  return skip;
}

FitResult core_fit(const std::vector<Vec3>& points, const std::size_t dims[3], Method method,
                   EnergyKind energy, unsigned threads) {
  FitInput input;
  input.points = points;
  input.nx = dims[0], input.ny = dims[1], input.nz = dims[2];
  FitSettings settings;
  settings.method = method;
  settings.energy = energy;
  settings.threads = threads;
  settings.ghosts = true;
  settings.refine = true;
  settings.terms = Terms::Plain;  // the probe computes the terms per field
  return fit(input, settings);
}

void rerefine(FitResult& r, unsigned threads) {
  RefineSettings refine;
  refine.threads = threads;
  refine_ensemble(r, skip_mask(r.kernels), refine);
}

void set_shape(Kernel& k, const Mat3& covariance) {
  const Eigen::SelfAdjointEigenSolver<Mat3> eigen(covariance);
  Mat3 rotation;
  for (int j = 0; j < 3; ++j) {
    rotation.col(j) = eigen.eigenvectors().col(2 - j);
    k.axes[j] = std::sqrt(std::max(eigen.eigenvalues()[2 - j], 1e-300));
  }
  if (rotation.determinant() < 0.0) rotation.col(2) = -rotation.col(2);
  k.rotation = rotation;
}

Mat3 covariance_of(const Kernel& k) {
  return k.rotation * k.axes.cwiseAbs2().asDiagonal() * k.rotation.transpose();
}

struct Score {
  double wave = 0, blob = 0, wave_max = 0, blob_max = 0;
};

// One row of the shape study: the default reconstruction (gradients + sweeps + clamp) for one method's
// kernel shapes, every one refined and with ghosts, against linear interpolation.
struct ShapeRow {
  std::string dataset, shapes;
  double seconds_shape = 0.0, seconds_total = 0.0;  // wall: the shapes alone; the whole fit
  double cpu_total = 0.0;                           // CPU seconds of the whole fit (every thread)
  std::vector<std::pair<Errors, Errors>> fields;    // (R1, linear) per field, in the order of `fields`
};

void print_shape_study(const std::vector<ShapeRow>& rows, const std::vector<std::string>& field_names) {
  std::printf(
      "\nShape study: (R1) defaults after each method's fit (refine + ghosts), RMS and max error as ratios "
      "to "
      "linear interpolation; 'vs PCA' = RMS / RMS of the PCA shapes. Seconds: wall time of the shape fit "
      "alone, of the whole fit (triangulation, guides, shapes, refinement, terms), CPU time of the whole "
      "fit.\n\n| dataset | shapes | shape fit s | fit total s | fit CPU s |");
  for (const std::string& f : field_names)
    std::printf(" %s RMS/lin | %s max/lin | %s vs PCA |", f.c_str(), f.c_str(), f.c_str());
  std::printf("\n|---|---|---|---|---|");
  for (std::size_t i = 0; i < field_names.size(); ++i) std::printf("---|---|---|");
  std::printf("\n");
  for (const ShapeRow& row : rows) {
    const ShapeRow* pca = nullptr;
    for (const ShapeRow& other : rows)
      if (other.dataset == row.dataset && other.shapes == "PCA") pca = &other;
    std::printf("| %s | %s | %.2f | %.2f | %.2f |", row.dataset.c_str(), row.shapes.c_str(),
                row.seconds_shape, row.seconds_total, row.cpu_total);
    for (std::size_t i = 0; i < row.fields.size(); ++i) {
      const Errors& e = row.fields[i].first;
      const Errors& linear = row.fields[i].second;
      std::printf(" %.3f | %.3f |", e.rms / linear.rms, e.max / linear.max);
      if (pca && i < pca->fields.size())
        std::printf(" %.3f |", e.rms / pca->fields[i].first.rms);
      else
        std::printf(" |");
    }
    std::printf("\n");
  }
  std::fflush(stdout);
}

int probe(const Options& options) {
  std::vector<ShapeRow> study;
  std::vector<std::string> field_names;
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
    const Samples samples = sample_tetrahedra(lm, options.samples, 20240601);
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
    field_names.clear();
    for (const auto& field : fields) field_names.push_back(field.first);
    ShapeRow lm_row{d.name, "LM (eq. 6 + penalty)", lm.seconds_shape, lm.seconds_fit, lm.cpu_fit, {}};
    for (const auto& [field_name, field] : fields) {
      const Case c = make_case(lm, field, samples);
      const Errors linear = errors_of(c.linear, c.exact, c.data_lo, c.data_hi);
      print_row(d.name, field_name, "linear", linear, linear, c.data_hi - c.data_lo, 0.0, nullptr);
      for (const char* name : {"normalised sum", "gradients", "gradients + sweeps, no limiter",
                               "default (gradients + sweeps + clamp)", "default + vertex limiter 0.5",
                               "gradients + sweeps + support limiter"}) {
        const Errors e = run(c, named(name, options.threads), d.name, field_name, std::string("LM ") + name,
                             linear, options.threads);
        if (std::string(name).rfind("default (", 0) == 0) lm_row.fields.emplace_back(e, linear);
      }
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
    struct ShapeMethod {
      std::string name;
      egk_method method;
      egk_energy energy;
    };
    const std::vector<ShapeMethod> methods = {{"isotropic", EGK_METHOD_ISOTROPIC, EGK_ENERGY_DEFAULT},
                                              {"PCA", EGK_METHOD_PCA, EGK_ENERGY_DEFAULT},
                                              {"LM paper energy", EGK_METHOD_LM, EGK_ENERGY_PAPER},
                                              {"PRAXIS", EGK_METHOD_PRAXIS, EGK_ENERGY_DEFAULT}};
    std::vector<ShapeRow> rows;
    for (const ShapeMethod& m : methods) {
      Fitted other;
      if (!fit_dataset(xyz, q, m.method, options.threads, other, m.energy)) return 1;
      std::fprintf(stderr, "%s %s: fit %.3f s, refine %.3f s\n", d.name.c_str(), m.name.c_str(),
                   other.seconds_fit, other.seconds_refine);
      ShapeRow row{d.name, m.name, other.seconds_shape, other.seconds_fit, other.cpu_fit, {}};
      for (const auto& [field_name, field] : fields) {
        const Case c = make_case(other, field, samples);
        const Errors linear = errors_of(c.linear, c.exact, c.data_lo, c.data_hi);
        run(c, named("normalised sum", options.threads), d.name, field_name, m.name + " normalised sum",
            linear, options.threads);
        row.fields.emplace_back(run(c, named("", options.threads), d.name, field_name, m.name + " default",
                                    linear, options.threads),
                                linear);
      }
      rows.push_back(row);
    }
    // Study order: isotropic, PCA, LM, LM paper energy, PRAXIS, then the core's fits: the reconstruction
    // objective (a PCA fit, then one pass of refit_for_reconstruction, refined again) and PCA shapes scaled.
    study.push_back(rows[0]);
    study.push_back(rows[1]);
    study.push_back(lm_row);
    study.push_back(rows[2]);
    study.push_back(rows[3]);
    std::size_t dims[3];
    plot3d_dims(xyz, dims);
    std::vector<Vec3> points(lm.kernels.size());
    for (std::size_t i = 0; i < points.size(); ++i) points[i] = lm.kernels[i].center;
    double cpu_start = cpu_seconds();
    const FitResult pca = core_fit(points, dims, egk::Method::Pca, EnergyKind::Default, options.threads);
    const double pca_cpu = cpu_seconds() - cpu_start;
    auto study_row = [&](const std::string& name, const FitResult& r, double shape_seconds,
                         double total_seconds, double cpu) {
      const Fitted f = from_result(r);
      ShapeRow row{d.name, name, shape_seconds, total_seconds, cpu, {}};
      for (const auto& [field_name, field] : fields) {
        const Case c = make_case(f, field, samples);
        const Errors linear = errors_of(c.linear, c.exact, c.data_lo, c.data_hi);
        row.fields.emplace_back(run(c, named("", options.threads), d.name, field_name, name + " default",
                                    linear, options.threads),
                                linear);
      }
      study.push_back(row);
    };
    for (double penalty : {0.3, 0.03}) {
      FitResult r = pca;
      DefectSettings settings;
      settings.penalty = penalty;
      settings.threads = options.threads;
      cpu_start = cpu_seconds();
      const DefectStats stats = refit_for_reconstruction(r.kernels, r.tets, r.representative, settings);
      const auto refine_start = Clock::now();
      rerefine(r, options.threads);
      const double refine_seconds = seconds_since(refine_start);
      const double cpu = pca_cpu + cpu_seconds() - cpu_start;
      std::fprintf(
          stderr, "%s reconstruction objective (penalty %g): defect %.4g -> %.4g, %zu evaluations, %.2f s\n",
          d.name.c_str(), penalty, stats.mean_before, stats.mean_after, stats.evaluations, stats.seconds);
      char label[96];
      std::snprintf(label, sizeof label, "reconstruction objective (defect, penalty %g)", penalty);
      study_row(label, r, pca.stats.seconds_fit + stats.seconds,
                pca.stats.seconds_total + stats.seconds + refine_seconds, cpu);
    }
    for (double scale : {0.85, 1.15}) {
      FitResult r = pca;
      for (Kernel& k : r.kernels) k.axes *= scale;
      rerefine(r, options.threads);
      char label[64];
      std::snprintf(label, sizeof label, "PCA shapes x %.2f", scale);
      study_row(label, r, pca.stats.seconds_fit, pca.stats.seconds_total, pca_cpu);
    }
  }
  if (!study.empty()) print_shape_study(study, field_names);
  return 0;
}

Score score(const FitResult& r, const std::vector<std::pair<std::string, Field>>& fields,
            const Samples& samples, unsigned threads) {
  const Fitted f = from_result(r);
  Score s;
  for (std::size_t i = 0; i < 2; ++i) {
    const Case c = make_case(f, fields[i].second, samples);
    const Errors linear = errors_of(c.linear, c.exact, c.data_lo, c.data_hi);
    ReconstructSettings settings;
    settings.threads = threads;
    const Reconstruction rec = prepare_reconstruction(c.kernels, f.tets, f.representative, settings);
    std::vector<double> got;
    reconstruct_points(rec, c.samples.points, got, nullptr, threads);
    const Errors e = errors_of(got, c.exact, c.data_lo, c.data_hi);
    (i == 0 ? s.wave : s.blob) = e.rms / linear.rms;
    (i == 0 ? s.wave_max : s.blob_max) = e.max / linear.max;
  }
  return s;
}

// M(x) = sum_k phi_k(x) (x - x_k)(x - x_k)^T, phi the normalised weights of (R1): the curvature term of
// (R1)'s error for a quadratic field, -1/2 tr(H M(x)), before the coefficients remove its part that they
// can interpolate from the data points.
Mat3 second_moment(const Reconstruction& r, const Vec3& x) {
  Mat3 m = Mat3::Zero();
  double total = 0.0;
  r.tree.for_each_containing(x, [&](std::uint32_t s) {
    const KernelTerm& t = r.terms[s];
    const Vec3 d = x - t.center;
    const double q = d.dot(t.quadric * d);
    if (q > r.q_max) return;
    const double w = t.amplitude * std::exp(-std::log(4.0) * q);
    total += w;
    m += w * d * d.transpose();
  });
  return total > 0.0 ? Mat3(m / total) : m;
}

double defect_measure(const FitResult& fr, unsigned threads, std::vector<double>* per_point);

// Volume-weighted mean over the tetrahedra of |M(x) - sum_v lambda_v(x) M(x_v)|^2 / |mean M|^2 at each
// tetrahedron's centroid and edge midpoints: how much of the curvature term oscillates inside the cells.
double defect_measure(const FitResult& fr, unsigned threads, std::vector<double>* per_point) {
  (void)threads;
  std::vector<double> point_volume;
  if (per_point) per_point->assign(fr.kernels.size(), 0.0), point_volume.assign(fr.kernels.size(), 0.0);
  const Reconstruction r = stored_reconstruction(fr.kernels, skip_mask(fr.kernels), 1e-3);
  std::vector<Mat3> at_vertex(fr.kernels.size(), Mat3::Zero());
  std::vector<char> done(fr.kernels.size(), 0);
  double sum = 0.0, volume_sum = 0.0;
  for (const Tet& t : fr.tets) {
    const Vec3& p0 = fr.kernels[t[0]].center;
    const double volume =
        std::abs((fr.kernels[t[1]].center - p0)
                     .dot((fr.kernels[t[2]].center - p0).cross(fr.kernels[t[3]].center - p0))) /
        6.0;
    if (!(volume > 0.0)) continue;
    Mat3 mv[4];
    for (int a = 0; a < 4; ++a) {
      if (!done[t[a]]) at_vertex[t[a]] = second_moment(r, fr.kernels[t[a]].center), done[t[a]] = 1;
      mv[a] = at_vertex[t[a]];
    }
    const Mat3 mean = 0.25 * (mv[0] + mv[1] + mv[2] + mv[3]);
    const double scale = mean.squaredNorm();
    if (!(scale > 0.0)) continue;
    double local = 0.0;
    Vec3 centroid = Vec3::Zero();
    for (int a = 0; a < 4; ++a) centroid += 0.25 * fr.kernels[t[a]].center;
    local += (second_moment(r, centroid) - mean).squaredNorm();
    for (int a = 0; a < 4; ++a)
      for (int b = a + 1; b < 4; ++b) {
        const Vec3 mid = 0.5 * (fr.kernels[t[a]].center + fr.kernels[t[b]].center);
        local += (second_moment(r, mid) - 0.5 * (mv[a] + mv[b])).squaredNorm();
      }
    sum += volume * local / (7.0 * scale);
    volume_sum += volume;
    if (per_point)
      for (int a = 0; a < 4; ++a)
        (*per_point)[t[a]] += volume * local / (7.0 * scale), point_volume[t[a]] += volume;
  }
  if (per_point)
    for (std::size_t i = 0; i < per_point->size(); ++i)
      if (point_volume[i] > 0.0) (*per_point)[i] /= point_volume[i];
  return volume_sum > 0.0 ? sum / volume_sum : 0.0;
}

int explore(const Options& options) {
  struct Dataset {
    std::string name, xyz, q;
  };
  const std::vector<Dataset> datasets = {{"bluntfin", "bluntfinxyz.bin", "bluntfinq.bin"},
                                         {"comb", "combxyz.bin", "combq.bin"}};
  for (const Dataset& d : datasets) {
    if (!options.only.empty() && options.only != d.name) continue;
    const std::string xyz = options.data_dir + "/" + d.xyz, q = options.data_dir + "/" + d.q;
    Fitted lm;
    if (!fit_dataset(xyz, q, EGK_METHOD_LM, options.threads, lm)) return 1;
    std::size_t dims[3];
    plot3d_dims(xyz, dims);
    std::vector<Vec3> points(lm.kernels.size());
    for (std::size_t i = 0; i < points.size(); ++i) points[i] = lm.kernels[i].center;
    Box box{points[0], points[0]};
    for (const Vec3& p : points) box.lo = box.lo.cwiseMin(p), box.hi = box.hi.cwiseMax(p);
    // Tuning samples: another seed than the report's.
    const Samples samples = sample_tetrahedra(lm, options.samples, 77);
    Vec3 nearest = points[0];
    for (const Vec3& p : points)
      if ((box.normalised(p) - Vec3::Constant(0.5)).norm() <
          (box.normalised(nearest) - Vec3::Constant(0.5)).norm())
        nearest = p;
    const std::vector<std::pair<std::string, Field>> fields = {
        {"wave", wave_field(box)}, {"blob", blob_field(box, box.normalised(nearest), 0.08)}};
    auto report = [&](const std::string& name, const FitResult& r) {
      const Score s = score(r, fields, samples, options.threads);
      const double defect = std::getenv("EGK_DEFECT") ? defect_measure(r, options.threads, nullptr) : 0.0;
      std::printf("| %s | %s | %.4f | %.4f | %.4f | %.4f | %.4g |\n", d.name.c_str(), name.c_str(), s.wave,
                  s.blob, s.wave_max, s.blob_max, defect);
      std::fflush(stdout);
    };
    const FitResult pca = core_fit(points, dims, Method::Pca, EnergyKind::Default, options.threads);
    const FitResult lmr = core_fit(points, dims, Method::Lm, EnergyKind::Default, options.threads);
    const FitResult iso = core_fit(points, dims, Method::Isotropic, EnergyKind::Default, options.threads);
    report("PCA", pca);
    report("LM", lmr);
    report("isotropic", iso);
    const char* env = std::getenv("EGK_EXPLORE");
    const std::string what = env ? env : "scale";
    if (what.find("scale") != std::string::npos)
      for (const FitResult* base : {&pca, &iso})
        for (double scale : {0.7, 0.85, 1.15, 1.3, 1.5}) {
          FitResult r = *base;
          for (Kernel& k : r.kernels) k.axes *= scale;
          rerefine(r, options.threads);
          char label[64];
          std::snprintf(label, sizeof label, "%s x %.2f", base == &pca ? "PCA" : "iso", scale);
          report(label, r);
        }
    if (what.find("metric") != std::string::npos) {
      // The grid's metric: covariance J J^T from central differences along i, j, k.
      const std::size_t nx = dims[0], ny = dims[1], nz = dims[2];
      auto at = [&](std::size_t i, std::size_t j, std::size_t k) { return points[i + nx * (j + ny * k)]; };
      for (double scale : {0.6, 0.75, 0.866, 1.0, 1.2}) {
        FitResult r = pca;
        for (std::size_t k = 0; k < nz; ++k)
          for (std::size_t j = 0; j < ny; ++j)
            for (std::size_t i = 0; i < nx; ++i) {
              const std::size_t idx[3] = {i, j, k}, n[3] = {nx, ny, nz};
              Mat3 jac;
              for (int a = 0; a < 3; ++a) {
                std::size_t lo[3] = {i, j, k}, hi[3] = {i, j, k};
                lo[a] = idx[a] > 0 ? idx[a] - 1 : idx[a];
                hi[a] = idx[a] + 1 < n[a] ? idx[a] + 1 : idx[a];
                jac.col(a) = (at(hi[0], hi[1], hi[2]) - at(lo[0], lo[1], lo[2])) / double(hi[a] - lo[a]);
              }
              Kernel& kernel = r.kernels[i + nx * (j + ny * k)];
              if (kernel.flags & (kFlagDuplicate | kFlagGhostPoint)) continue;
              if (!(std::abs(jac.determinant()) > 0.0)) continue;
              set_shape(kernel, scale * scale * jac * jac.transpose());
            }
        for (std::size_t i = 0; i < r.kernels.size(); ++i)
          if (r.representative[i] != Index(i))
            r.kernels[i].axes = r.kernels[r.representative[i]].axes,
            r.kernels[i].rotation = r.kernels[r.representative[i]].rotation;
        rerefine(r, options.threads);
        char label[64];
        std::snprintf(label, sizeof label, "grid metric x %.3f", scale);
        report(label, r);
      }
    }
    if (what.find("oracle") != std::string::npos) {
      // Diagnostics on the PCA kernels: the error with the field's exact gradients (coefficients by the
      // same sweeps, done here), and the error split into samples in tetrahedra touching the boundary.
      const Fitted f = from_result(pca);
      std::vector<char> boundary_point(f.kernels.size(), 0);
      {
        std::vector<Vec3> gp = points;
        std::vector<Tet> gt = f.tets;
        add_mirror_ghosts(gp, gt);
        for (std::size_t t = f.tets.size(); t < gt.size(); ++t)
          for (int v = 0; v < 3; ++v) boundary_point[gt[t][v]] = 1;
      }
      for (std::size_t i = 0; i < 2; ++i) {
        const Case c = make_case(f, fields[i].second, samples);
        const Errors linear = errors_of(c.linear, c.exact, c.data_lo, c.data_hi);
        ReconstructSettings settings;
        settings.threads = options.threads;
        const Reconstruction base = prepare_reconstruction(c.kernels, f.tets, f.representative, settings);
        std::vector<double> got;
        reconstruct_points(base, c.samples.points, got, nullptr, options.threads);
        double in2 = 0, in_lin2 = 0, out2 = 0, out_lin2 = 0;
        std::size_t in_n = 0, out_n = 0;
        for (std::size_t s = 0; s < got.size(); ++s) {
          const Tet& t = f.tets[c.samples.tet[s]];
          const bool at_boundary =
              boundary_point[t[0]] || boundary_point[t[1]] || boundary_point[t[2]] || boundary_point[t[3]];
          const double e = got[s] - c.exact[s], l = c.linear[s] - c.exact[s];
          (at_boundary ? out2 : in2) += e * e;
          (at_boundary ? out_lin2 : in_lin2) += l * l;
          ++(at_boundary ? out_n : in_n);
        }
        std::printf(
            "| %s | %s PCA: interior %zu samples RMS %.4g (%.3f x linear), boundary tets %zu RMS %.4g (%.3f "
            "x) |\n",
            d.name.c_str(), fields[i].first.c_str(), in_n, std::sqrt(in2 / double(in_n)),
            std::sqrt(in2 / in_lin2), out_n, std::sqrt(out2 / double(std::max<std::size_t>(out_n, 1))),
            std::sqrt(out2 / std::max(out_lin2, 1e-300)));
        // Exact gradients.
        ReconstructSettings none = settings;
        none.solver = CoefficientSolver::None;
        Reconstruction r = prepare_reconstruction(c.kernels, f.tets, f.representative, none);
        const Field& field = fields[i].second;
        const double step = 1e-6 * (box.hi - box.lo).norm();
        for (KernelTerm& t : r.terms)
          for (int a = 0; a < 3; ++a) {
            Vec3 e = Vec3::Zero();
            e[a] = step;
            t.gradient[a] = (field(t.center + e) - field(t.center - e)) / (2.0 * step);
          }
        for (int exact_c = 0; exact_c < 2; ++exact_c) {
          Reconstruction rr = r;
          std::vector<Vec3> centres;
          std::vector<double> target;
          for (const KernelTerm& t : rr.terms) centres.push_back(t.center), target.push_back(t.coefficient);
          double last = HUGE_VAL;
          for (int sweep = 0; exact_c && sweep < 20; ++sweep) {
            std::vector<double> fitted;
            reconstruct_points(rr, centres, fitted, nullptr, options.threads);
            double res = 0;
            for (std::size_t s = 0; s < fitted.size(); ++s)
              res += (target[s] - fitted[s]) * (target[s] - fitted[s]);
            res = std::sqrt(res / double(fitted.size()));
            if (res > 0.9 * last) break;
            last = res;
            for (std::size_t s = 0; s < fitted.size(); ++s) rr.terms[s].coefficient += target[s] - fitted[s];
          }
          reconstruct_points(rr, c.samples.points, got, nullptr, options.threads);
          const Errors e = errors_of(got, c.exact, c.data_lo, c.data_hi);
          std::printf("| %s | %s PCA exact gradients, %s: RMS %.3f x linear, max %.3f x |\n", d.name.c_str(),
                      fields[i].first.c_str(), exact_c ? "sweeps" : "c = f", e.rms / linear.rms,
                      e.max / linear.max);
        }
      }
      std::fflush(stdout);
    }
    if (what.find("adapt") != std::string::npos) {
      // Local scale adaptation driven by the star defect of the PCA kernels.
      std::vector<double> local;
      defect_measure(pca, options.threads, &local);
      std::vector<double> sorted;
      for (std::size_t i = 0; i < local.size(); ++i)
        if (pca.representative[i] == Index(i)) sorted.push_back(local[i]);
      std::sort(sorted.begin(), sorted.end());
      std::printf("| %s | star defect quantiles 10/50/90/99 %%: %.3g %.3g %.3g %.3g |\n", d.name.c_str(),
                  sorted[sorted.size() / 10], sorted[sorted.size() / 2], sorted[sorted.size() * 9 / 10],
                  sorted[sorted.size() * 99 / 100]);
      for (double up : {0.5, 0.2, 0.05})
        for (double down : {0.0, 0.01}) {
          FitResult r = pca;
          std::size_t grown = 0, shrunk = 0;
          for (std::size_t i = 0; i < r.kernels.size(); ++i) {
            const double dfx = local[r.representative[i]];
            if (dfx > up)
              r.kernels[i].axes *= 1.15, ++grown;
            else if (dfx < down)
              r.kernels[i].axes *= 0.9, ++shrunk;
          }
          rerefine(r, options.threads);
          char label[96];
          std::snprintf(label, sizeof label, "PCA, x1.15 where defect > %g (%zu), x0.9 where < %g (%zu)", up,
                        grown, down, shrunk);
          report(label, r);
        }
    }
    if (what.find("defect") != std::string::npos) {
      const char* penalties = std::getenv("EGK_PENALTIES");
      std::vector<double> list;
      for (const char* p = penalties ? penalties : "1"; *p;) {
        char* end = nullptr;
        list.push_back(std::strtod(p, &end));
        p = *end ? end + 1 : end;
      }
      for (double penalty : list) {
        FitResult r = pca;
        DefectSettings settings;
        settings.penalty = penalty;
        settings.threads = options.threads;
        const DefectStats stats = refit_for_reconstruction(r.kernels, r.tets, r.representative, settings);
        rerefine(r, options.threads);
        double volume_ratio = 0.0;
        std::size_t count = 0;
        for (std::size_t i = 0; i < r.kernels.size(); ++i)
          if (r.representative[i] == Index(i))
            volume_ratio += std::log(r.kernels[i].axes.prod() / pca.kernels[i].axes.prod()), ++count;
        char label[160];
        std::snprintf(
            label, sizeof label,
            "defect objective from PCA, penalty %g: defect %.4g -> %.4g, %.0f evaluations/kernel, %.1f s, "
            "mean volume x %.3f",
            penalty, stats.mean_before, stats.mean_after,
            double(stats.evaluations) / double(std::max<std::size_t>(stats.kernels, 1)), stats.seconds,
            std::exp(volume_ratio / double(count)));
        report(label, r);
      }
    }
    if (what.find("aniso") != std::string::npos)
      for (double power : {0.0, 0.5, 1.5, 2.0}) {
        // Axis ratios of PCA raised to a power at the same volume.
        FitResult r = pca;
        for (Kernel& k : r.kernels) {
          const double mean = std::cbrt(k.axes.prod());
          for (int a = 0; a < 3; ++a) k.axes[a] = mean * std::pow(k.axes[a] / mean, power);
        }
        rerefine(r, options.threads);
        char label[64];
        std::snprintf(label, sizeof label, "PCA anisotropy ^ %.1f", power);
        report(label, r);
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
    else if (arg == "--explore")
      options.explore = true;
    else if (arg == "--dataset" && i + 1 < argc)
      options.only = argv[++i];
    else if (options.data_dir.empty() && arg[0] != '-')
      options.data_dir = arg;
    else {
      std::fprintf(stderr,
                   "usage: reconstruct_probe DATA_DIR [--threads N] [--samples N] [--study] [--timing] "
                   "[--explore] [--dataset bluntfin|comb]\n");
      return 2;
    }
  }
  if (options.data_dir.empty() || options.threads < 1) {
    std::fprintf(stderr, "usage: reconstruct_probe DATA_DIR [--threads N] [--samples N] [--study]\n");
    return 2;
  }
  return options.explore ? explore(options) : probe(options);
}
