#include "transfer.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include <sys/stat.h>

#include "errors.hpp"

namespace egk {
namespace {

// Anchors of matplotlib's viridis at t = 0, 1/9, ..., 1 (published values): the one copy in egk
// (egk_viridis gives it to plugins and the program).
const double kViridis[10][3] = {{68, 1, 84},    {72, 40, 120},  {62, 73, 137},  {49, 104, 142},
                                {38, 130, 142}, {31, 158, 137}, {53, 183, 121}, {110, 206, 88},
                                {181, 222, 43}, {253, 231, 37}};

// A transfer-function file is small: a regular file of at most kMaxTransferBytes (a FIFO or device would
// be read forever).
constexpr std::size_t kMaxTransferBytes = 1 << 20;

std::ifstream open_transfer_file(const std::string& spec) {
  struct stat status;
  if (stat(spec.c_str(), &status) != 0)
    throw Error(ErrorCode::Io,
                "transfer '" + spec + "' is no preset (viridis, grey, step:V) and no readable file");
  if (!S_ISREG(status.st_mode))
    throw Error(ErrorCode::Io, "transfer '" + spec + "' is not a regular file (a folder, device or FIFO)");
  if (std::size_t(status.st_size) > kMaxTransferBytes)
    throw Error(ErrorCode::Format, "transfer '" + spec + "' has " + std::to_string(status.st_size) +
                                       " bytes: a transfer function file has at most 1 MiB");
  std::ifstream file(spec);
  if (!file) throw Error(ErrorCode::Io, "transfer '" + spec + "' cannot be read");
  return file;
}

}  // namespace

void viridis(double t, double rgb[3]) {
  t = std::clamp(t, 0.0, 1.0) * 9.0;
  const int i = std::min(8, int(t));
  for (int c = 0; c < 3; ++c)
    rgb[c] = (kViridis[i][c] * (1.0 - (t - i)) + kViridis[i + 1][c] * (t - i)) / 255.0;
}

TransferFunction transfer_from_spec(const std::string& spec, double value_lo, double value_hi,
                                    double opacity_length) {
  TransferFunction tf;
  tf.opacity_length = opacity_length;
  if (value_hi <= value_lo) value_hi = value_lo + 1.0;
  const double span = value_hi - value_lo;
  if (spec == "viridis") {
    for (int k = 0; k < 10; ++k) {
      const double t = k / 9.0;
      tf.points.push_back(
          {value_lo + t * span, kViridis[k][0] / 255, kViridis[k][1] / 255, kViridis[k][2] / 255, 0.6 * t});
    }
    return tf;
  }
  if (spec == "grey") {
    tf.points = {{value_lo, 0, 0, 0, 0.0}, {value_hi, 1, 1, 1, 0.5}};
    return tf;
  }
  if (spec.rfind("step:", 0) == 0) {
    char* end = nullptr;
    const double level = std::strtod(spec.c_str() + 5, &end);
    if (end == spec.c_str() + 5 || *end != '\0' || !std::isfinite(level))
      throw Error(ErrorCode::InvalidArgument, "transfer '" + spec + "': step needs a number, e.g. step:0.5");
    tf.points = {{level, 1, 1, 1, 0.0}, {level, 1, 1, 1, 1.0}};
    return tf;
  }
  std::ifstream file = open_transfer_file(spec);
  std::string line;
  int number = 0;
  while (std::getline(file, line)) {
    ++number;
    const std::size_t hash = line.find('#');
    if (hash != std::string::npos) line.erase(hash);
    std::istringstream in(line);
    std::string first;
    if (!(in >> first)) continue;
    const std::string where = spec + ": line " + std::to_string(number);
    if (first == "opacity_length") {
      if (!(in >> tf.opacity_length) || !(tf.opacity_length > 0) || !std::isfinite(tf.opacity_length))
        throw Error(ErrorCode::Format, where + ": opacity_length needs a finite number > 0");
      continue;
    }
    TransferFunction::Point p;
    std::istringstream value(first);
    if (!(value >> p.value) || !std::isfinite(p.value) || !(in >> p.r >> p.g >> p.b >> p.a))
      throw Error(ErrorCode::Format, where + ": expected 'VALUE R G B A'");
    for (double c : {p.r, p.g, p.b, p.a})
      if (!(c >= 0.0 && c <= 1.0)) throw Error(ErrorCode::Format, where + ": R G B A must be in [0, 1]");
    tf.points.push_back(p);
  }
  if (tf.points.empty()) throw Error(ErrorCode::Format, spec + ": no control points");
  std::stable_sort(
      tf.points.begin(), tf.points.end(),
      [](const TransferFunction::Point& a, const TransferFunction::Point& b) { return a.value < b.value; });
  return tf;
}

}  // namespace egk
