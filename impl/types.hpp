// Shared numeric types of the egk core.
#pragma once
#include <Eigen/Dense>
#include <cstdint>
#include <vector>

namespace egk {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Index = std::int64_t;

// Kernel flag bits; the C ABI pins the same numbers (capi static_asserts them).
enum KernelFlag : std::uint32_t {
  kFlagDuplicate = 1u,
  kFlagPcaFallback = 2u,
  kFlagBounded = 4u,
  kFlagDegenerate = 8u,
  kFlagBoundary = 16u,
  kFlagFarGuide = 32u,
  kFlagGhostPoint = 64u,  // a caller's ghost (halo) point: shapes the mesh and guides, gets no kernel
  kFlagFlattened = 128u,  // compact: flattened against the convex hull (hull.hpp)
};

// One fitted kernel (docs/api.md conventions: world = center + R * local, axes of the 0.25 iso-surface).
struct Kernel {
  Vec3 center = Vec3::Zero();
  double value = 0.0;
  double amplitude = 1.0;  // scales g; 1 = the paper's kernel, other values from the refinement
  Mat3 rotation = Mat3::Identity();
  Vec3 axes = Vec3::Ones();
  double energy = 0.0;          // minimised objective
  double initial_energy = 0.0;  // objective at the PCA guess
  double paper_energy = 0.0;    // eq. 6 alone
  double guide_radius = 0.0;    // largest guide distance
  std::uint32_t guide_count = 0;
  std::uint32_t flags = 0;
  std::uint32_t iterations = 0;  // minimiser iterations (LM steps incl. restarts; PRAXIS evaluations)
  // The kernel's first-order term of the reconstruction (reconstruct.hpp, R1): the field near the kernel
  // is coefficient + gradient . (x - center). coefficient = value and gradient = 0 give the paper's
  // normalised sum; set_plain_terms() restores that.
  double coefficient = 0.0;
  Vec3 gradient = Vec3::Zero();
};

// coefficient = value, gradient = 0 for every kernel: the paper's normalised sum.
inline void set_plain_terms(std::vector<Kernel>& kernels) {
  for (Kernel& k : kernels) {
    k.coefficient = k.value;
    k.gradient = Vec3::Zero();
  }
}

// Q = R diag(1/a^2, 1/b^2, 1/c^2) R^T (paper eq. 4).
inline Mat3 quadric_of(const Kernel& k) {
  return k.rotation * k.axes.cwiseInverse().cwiseAbs2().asDiagonal() * k.rotation.transpose();
}

}  // namespace egk
