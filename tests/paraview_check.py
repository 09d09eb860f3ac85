# Run by tests/paraview_check.sh: xvfb-run pvbatch tests/paraview_check.py PLUGINS_MD KERNELS.csv OUT_DIR \
#     KERNELS.vtu [KERNELS.vtk ...]
# ParaView loads egk's files and draws the kernels by the recipes of docs/plugins.md ("ParaView"): its two
# Python blocks run as written, the file name replaced. Checked against the kernel CSV (numpy, no VTK):
#   - the reader: one point per kernel (twins and ghost points dropped) at its centre, `size` = max(a, b, c);
#   - Tensor Glyph: along each axis every kernel's glyph reaches the fitted ellipsoid's half extent
#     h_i = sqrt(sum_j (R_ij a_j)^2), short by no more than the polyhedral sphere allows (bound below), and
#     the glyphs' bounds are the union of the ellipsoids' boxes within that;
#   - renders (parallel camera down -z, PNGs in OUT_DIR): the glyphs' pixels span their bounds; the
#     recipe's Point Gaussian splats are drawn; as `Plain circle` at Gaussian Radius 1 they span the
#     centres +- size.
# pvbatch 5.11 needs an X display (xvfb-run).
import math
import os
import re
import sys
import time

import numpy as np
from paraview import servermanager
from paraview.simple import Delete, Hide, SaveScreenshot
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkIOImage import vtkPNGReader

docs, csv_path, out = sys.argv[1:4]
files = sys.argv[4:]
passed = failed = 0
start = time.time()
W, H = 800, 600
BACKGROUND = (0.32, 0.34, 0.43)


def log(text):
    print("[%5.1f s] %s" % (time.time() - start, text), flush=True)


def check(ok, what):
    global passed, failed
    if ok:
        passed += 1
    else:
        failed += 1
        log("FAIL: " + what)
    return ok


def recipe_blocks(path):
    """The Python blocks of the ParaView section, as a reader of the docs sees them."""
    with open(path, encoding="utf-8") as f:
        text = f.read()
    section = text.split("\n## ParaView\n", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```python\n(.*?)```", section, re.S)


def frame(view, lo, hi):
    """Parallel camera down -z over the box lo..hi; returns world -> pixel (x: axis 0, y: axis 1)."""
    centre = [(lo[i] + hi[i]) / 2 for i in range(3)]
    scale = 0.55 * max(hi[1] - lo[1], (hi[0] - lo[0]) * H / W)  # half the view's height, 10 % margin
    view.CameraParallelProjection = 1
    view.CameraFocalPoint = centre
    view.CameraPosition = [centre[0], centre[1], hi[2] + 10 * (hi[2] - lo[2] + scale)]
    view.CameraViewUp = [0, 1, 0]
    view.CameraParallelScale = scale
    pixel = 2 * scale / H
    return lambda x, axis: (x - centre[axis]) / pixel + (W if axis == 0 else H) / 2


def pixel_box(to_pixel, lo, hi):
    return (to_pixel(lo[0], 0), to_pixel(hi[0], 0), to_pixel(lo[1], 1), to_pixel(hi[1], 1))


def screenshot(view, name):
    """Renders the view into OUT_DIR/name; returns the fraction of pixels that differ from the background
    and their box in pixels (x0, x1, y0, y1; rows from the bottom, vtkPNGReader's lower-left origin)."""
    png = os.path.join(out, name)
    SaveScreenshot(png, view, ImageResolution=[W, H])  # renders (simple.Render would reset the camera)
    reader = vtkPNGReader()
    reader.SetFileName(png)
    reader.Update()
    image = reader.GetOutput()
    w, h, _ = image.GetDimensions()
    rgb = vtk_to_numpy(image.GetPointData().GetScalars()).reshape(h, w, -1)[:, :, :3].astype(float)
    lit = np.abs(rgb - 255 * np.array(BACKGROUND)).sum(axis=2) > 6
    if not lit.any():
        return 0.0, None
    ys, xs = np.nonzero(lit)
    return lit.mean(), (xs.min(), xs.max() + 1, ys.min(), ys.max() + 1)


def drawn(fraction, what):
    return check(fraction > 0.005,
                 "%s: only %.4f of the pixels differ from the background" % (what, fraction))


# The kernels from the CSV: twins (flag 1) and ghost points (64) are not exported to VTK.
with open(csv_path) as f:
    header = f.readline().strip().split(",")
table = np.loadtxt(csv_path, delimiter=",", skiprows=1, ndmin=2)
col = {name: i for i, name in enumerate(header)}
table = table[(table[:, col["flags"]].astype(np.int64) & (1 | 64)) == 0]
centres = table[:, [col["x"], col["y"], col["z"]]]
axes = table[:, [col["a"], col["b"], col["c"]]]
rotation = table[:, [col["r%d%d" % (r, c)] for r in range(3) for c in range(3)]].reshape(-1, 3, 3)
# The ellipsoid c + R diag(a) u, |u| = 1, reaches h_i = |row i of R diag(a)| along axis i.
half = np.sqrt(np.einsum("kij,kj->ki", rotation**2, axes**2))
size = axes.max(axis=1)
n = len(table)
want_lo, want_hi = (centres - half).min(axis=0), (centres + half).max(axis=0)
log("kernels: %d; ellipsoids' box %s .. %s" % (n, want_lo, want_hi))

blocks = recipe_blocks(docs)
check(len(blocks) == 2, "docs: %d Python blocks in the ParaView section, not 2" % len(blocks))
glyph_recipe, splat_recipe = (blocks + ["", ""])[:2]
check('OpenDataFile("kernels.vtu")' in glyph_recipe, "docs: the glyph recipe opens no kernels.vtu")


def check_glyphs(ext, glyphs):
    """Each kernel's glyph and the glyphs' bounds against the ellipsoids; returns the bounds."""
    sphere = glyphs.GlyphType
    theta, phi = sphere.ThetaResolution, sphere.PhiResolution
    # vtkSphereSource: the poles and phi - 2 rings of theta points, latitudes 180/(phi - 1) degrees
    # apart, longitudes 360/theta. Every direction is within d of a vertex, cos d >= cos(90/(phi - 1)) -
    # (1 - cos(180/theta)), so the inscribed polyhedron's support in any direction, hence its extent along
    # an axis, is at least (1 - shortfall) of the ellipsoid's (10.1 % at the default 8 and 8).
    shortfall = (1 - math.cos(math.radians(90 / (phi - 1)))) + (1 - math.cos(math.radians(180 / theta)))
    per_glyph = 2 + theta * (phi - 2)
    glyphs.UpdatePipeline()
    bounds = glyphs.GetDataInformation().GetBounds()
    got_lo, got_hi = np.array(bounds[0::2]), np.array(bounds[1::2])
    points = vtk_to_numpy(servermanager.Fetch(glyphs).GetPoints().GetData()).astype(float)
    if not check(len(points) == n * per_glyph,
                 "%s: %d glyph points, not %d kernels x %d" % (ext, len(points), n, per_glyph)):
        return got_lo, got_hi
    points = points.reshape(n, per_glyph, 3)  # vtkTensorGlyph writes the glyphs in input order
    # The glyphs' points are float32: a few of its rounding steps (2^-24 relative) at the coordinates.
    slack = 4 * 2.0**-24 * (np.abs(centres) + half)
    for side, reach in (("+", points.max(axis=1) - centres), ("-", centres - points.min(axis=1))):
        ratio = reach / half
        log("%s: glyph reach / ellipsoid half extent, %s side: min %.6f, max %.6f (allowed %.6f .. 1)"
            % (ext, side, ratio.min(), ratio.max(), 1 - shortfall))
        check(np.all(reach <= half + slack),
              "%s: a glyph reaches past its ellipsoid (%s side, ratio %.6f)" % (ext, side, ratio.max()))
        check(np.all(reach >= (1 - shortfall) * half - slack), "%s: a glyph falls short of its ellipsoid "
              "(%s side, ratio %.6f < %.6f)" % (ext, side, ratio.min(), 1 - shortfall))
    # The union: hi_i = max_k (c_k + reach_k) lies in [want_hi - shortfall h_k*, want_hi], k* the kernel
    # that gives the ellipsoids' bound (float slack aside); the same for lo.
    k_hi, k_lo = (centres + half).argmax(axis=0), (centres - half).argmin(axis=0)
    room_hi = shortfall * half[k_hi, range(3)] + slack.max(axis=0)
    room_lo = shortfall * half[k_lo, range(3)] + slack.max(axis=0)
    for i, name in enumerate("xyz"):
        log("%s: %s bounds expected %.9g .. %.9g, glyphs %.9g .. %.9g (allowed shortfall %.3g, %.3g)"
            % (ext, name, want_lo[i], want_hi[i], got_lo[i], got_hi[i], room_lo[i], room_hi[i]))
    check(np.all(got_hi <= want_hi + slack.max(axis=0)) and np.all(got_lo >= want_lo - slack.max(axis=0)),
          "%s: the glyphs' bounds exceed the ellipsoids' box" % ext)
    check(np.all(got_hi >= want_hi - room_hi) and np.all(got_lo <= want_lo + room_lo),
          "%s: the glyphs' bounds fall short of the ellipsoids' box" % ext)
    return got_lo, got_hi



def render_matches(view, name, what, want, bounds):
    """Renders to name and checks that the lit pixels' box is within 2 px of want (the expected box)."""
    fraction, box = screenshot(view, name)
    log("%s: %.1f %% lit, pixel box %s, expected %s" % (what, 100 * fraction, box, tuple(round(e, 1) for e in want)))
    if drawn(fraction, what):
        error = max(abs(g - e) for g, e in zip(box, want))
        check(error <= 2, "%s: the lit pixels are %.1f px off %s" % (what, error, bounds))

def check_file(path, ns):
    ext = os.path.splitext(path)[1][1:]
    exec(glyph_recipe.replace('"kernels.vtu"', repr(path)), ns)
    kernels, glyphs, view = ns["kernels"], ns["glyphs"], ns["view"]
    view.ViewSize = [W, H]
    view.OrientationAxesVisibility = 0
    view.UseColorPaletteForBackground = 0
    view.Background = list(BACKGROUND)

    data = servermanager.Fetch(kernels)
    points = vtk_to_numpy(data.GetPoints().GetData())
    sizes = data.GetPointData().GetArray("size")
    if not check(len(points) == n and sizes is not None, "%s: %d points (%d kernels), size array %s"
                 % (ext, len(points), n, "present" if sizes is not None else "missing")):
        return
    check(np.array_equal(points, centres), "%s: the points are not the kernels' centres" % ext)
    check(np.array_equal(vtk_to_numpy(sizes), size), "%s: size is not max(a, b, c)" % ext)

    got_lo, got_hi = check_glyphs(ext, glyphs)
    to_pixel = frame(view, got_lo, got_hi)
    render_matches(view, "paraview_glyphs_%s.png" % ext, "%s glyph render" % ext,
                   pixel_box(to_pixel, got_lo, got_hi), "the glyphs' bounds")
    Hide(glyphs, view)

    exec(splat_recipe, ns)
    splats = ns["splats"]
    disc_lo, disc_hi = (centres - size[:, None]).min(axis=0), (centres + size[:, None]).max(axis=0)
    # Gaussian Blur: opacity exp(-r^2 / 2 sigma^2), sigma = size x Gaussian Radius, not cut off at 3 sigma:
    # it fills the triangle around the 3 sigma circle (Custom Triangle Scale 3), whose corners are at
    # 6 sigma. It is still 0.25 at r = size (Gaussian Radius 0.6005612), plainly lit.
    sigma = size[:, None] * splats.GaussianRadius
    far_lo, far_hi = (centres - 6 * sigma).min(axis=0), (centres + 6 * sigma).max(axis=0)
    to_pixel = frame(view, far_lo, far_hi)
    fraction, box = screenshot(view, "paraview_splats_%s.png" % ext)
    log("%s splat render (%s, Gaussian Radius %g): %.1f %% lit, pixel box %s"
        % (ext, splats.ShaderPreset, splats.GaussianRadius, 100 * fraction, box))
    if drawn(fraction, "%s splat render" % ext):
        inner, outer = pixel_box(to_pixel, disc_lo, disc_hi), pixel_box(to_pixel, far_lo, far_hi)
        check(box[0] <= inner[0] + 2 and box[1] >= inner[1] - 2 and box[2] <= inner[2] + 2
              and box[3] >= inner[3] - 2,
              "%s splat render: lit pixels %s do not cover the centres +- size %s" % (ext, box, inner))
        check(box[0] >= outer[0] - 2 and box[1] <= outer[1] + 2 and box[2] >= outer[2] - 2
              and box[3] <= outer[3] + 2,
              "%s splat render: lit pixels %s past the 6 sigma box %s" % (ext, box, outer))

    splats.ShaderPreset = "Plain circle"
    splats.GaussianRadius = 1.0
    to_pixel = frame(view, disc_lo, disc_hi)
    render_matches(view, "paraview_discs_%s.png" % ext, "%s disc render (Plain circle, radius size)" % ext,
                   pixel_box(to_pixel, disc_lo, disc_hi), "the centres +- size")


for path in files:
    ns = {}
    try:
        check_file(path, ns)
    finally:  # the next file starts from an empty view
        for name in ("glyphs", "kernels"):
            if name in ns:
                Hide(ns[name], ns["view"])
                Delete(ns[name])

print("paraview_check: %d passed, %d failed" % (passed, failed), flush=True)
# os._exit, not sys.exit: SystemExit skips ParaView's finalisation, and pvbatch 5.11 then fails on an X
# error (GLXBadContext) while closing the display, exit status 1 even after sys.exit(0).
os._exit(1 if failed or not passed else 0)
