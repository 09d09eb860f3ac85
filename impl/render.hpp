// Software splatting (paper section 5): X-ray rendering with exact footprints of elliptical kernels.
#pragma once
#include <vector>

#include "types.hpp"

namespace egk {

// Orthographic orbit camera. World point x maps to screen (r.(x - target), u.(x - target)) in world
// units and depth d.(x - target), d pointing away from the viewer; pixel (i, j) (row 0 at the top)
// covers the square of side `pixel_size` centred on screen ((i + 0.5 - width/2), (height/2 - j - 0.5))
// times pixel_size.
struct Camera {
  Vec3 target = Vec3::Zero();
  Mat3 view = Mat3::Identity();  // rows r, u, d
  int width = 512, height = 512;
  double pixel_size = 1.0;
};

// A camera at azimuth/elevation (degrees; azimuth around +z from +x, elevation towards +z) looking at
// the centre of the points' bounding box, with the box's bounding sphere filling the shorter image side
// at zoom 1 (zoom 2 = twice as close).
Camera orbit_camera(const std::vector<Vec3>& points, double azimuth, double elevation, int width, int height,
                    double zoom);

struct XrayImage {
  int width = 0, height = 0;
  double pixel_size = 1.0;
  std::vector<double> weight;     // sum_k  integral along the ray of amp_k g_k
  std::vector<double> value_sum;  // sum_k f_k * the same
};

// Each kernel's footprint is the exact line integral of amp * 0.25^q: with Sigma = R diag(a^2/(2 ln 4)) R^T
// in view space and A its 2x2 screen block, F(p) = amp sqrt(2 pi det Sigma / det A) exp(-p^T A^-1 p / 2),
// evaluated at pixel centres and truncated where exp(...) < cutoff. Workers own bands of rows; each pixel
// sums its kernels in index order (deterministic). Kernels flagged in skip are left out.
XrayImage render_xray(const std::vector<Kernel>& kernels, const std::vector<char>& skip, const Camera& camera,
                      double cutoff, unsigned threads);

}  // namespace egk
