// Transfer functions for composited rendering: presets and a small text format; the viridis colour map.
#pragma once
#include <string>

#include "render.hpp"

namespace egk {

// The viridis colour map (anchors at t = 0, 1/9, ..., 1): t in [0, 1] -> sRGB in [0, 1].
void viridis(double t, double rgb[3]);

// spec: "viridis" | "grey" | "step:V" | a file path. Presets span [value_lo, value_hi] (the kernels' value
// range); a file gives absolute values. opacity_length is the default for presets and files that do not
// set one. File format (one item a line, '#' starts a comment; a regular file of at most 1 MiB):
//   opacity_length L
//   VALUE R G B A        (control points, any order; R, G, B, A in [0, 1])
// Throws Error(Io / Format / InvalidArgument) with the line number.
TransferFunction transfer_from_spec(const std::string& spec, double value_lo, double value_hi,
                                    double opacity_length);

}  // namespace egk
