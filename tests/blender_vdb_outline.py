# Run by tests/blender_check.sh: blender -b --factory-startup -noaudio --python tests/blender_vdb_outline.py -- \
#     VOLUME.vdb KERNELS.csv OUT.png EXPECT NI NJ NK
# Imports egk's VDB alone, gives it a Principled Volume on its density grid, renders it with Cycles from
# above (orthographic, transparent film) and compares the pixels the volume covers with the mesh's
# outline: the boundary faces of the structured grid (the kernel CSV's centres, NI x NJ x NK) projected
# by the same camera and filled, dilated by a few pixels. EXPECT "inside": at most 0.5 % of the covered pixels lie outside the outline (the default VDB,
# active only inside the mesh); "outside": more than 5 % do (a VDB of the kernels' whole support, the
# control that shows the check can fail).
import csv
import sys

import bpy
import mathutils
from bpy_extras.object_utils import world_to_camera_view

args = sys.argv[sys.argv.index("--") + 1:]
vdb, kernels_csv, out_png, expect = args[0], args[1], args[2], args[3]
dims = [int(v) for v in args[4:7]]  # the structured grid's points per axis (the CSV lists them i fastest)
WIDTH, HEIGHT, DILATE = 200, 120, 3

points = []
with open(kernels_csv, newline="") as f:
    for row in csv.DictReader(f):
        points.append(mathutils.Vector((float(row["x"]), float(row["y"]), float(row["z"]))))
lo = [min(p[a] for p in points) for a in range(3)]
hi = [max(p[a] for p in points) for a in range(3)]
centre = mathutils.Vector([(a + b) / 2 for a, b in zip(lo, hi)])

bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.object.volume_import(filepath=vdb)
volume_object = [o for o in bpy.context.scene.objects if o.type == "VOLUME"][0]
material = bpy.data.materials.new("density")
material.use_nodes = True
nodes = material.node_tree.nodes
for node in list(nodes):
    if node.type != "OUTPUT_MATERIAL":
        nodes.remove(node)
shader = nodes.new("ShaderNodeVolumePrincipled")
shader.inputs["Density"].default_value = 5.0
shader.inputs["Density Attribute"].default_value = "density"
shader.inputs["Emission Strength"].default_value = 1.0
output = [n for n in nodes if n.type == "OUTPUT_MATERIAL"][0]
material.node_tree.links.new(shader.outputs["Volume"], output.inputs["Volume"])
volume_object.data.materials.append(material)

scene = bpy.context.scene
scene.render.engine = "CYCLES"
scene.cycles.device = "CPU"
scene.cycles.samples = 4
scene.cycles.use_denoising = False  # Debian builds Blender without OpenImageDenoise
scene.render.film_transparent = True
scene.render.image_settings.color_mode = "RGBA"
scene.render.resolution_x, scene.render.resolution_y = WIDTH, HEIGHT
scene.render.resolution_percentage = 100
camera_data = bpy.data.cameras.new("camera")
camera_data.type = "ORTHO"
# The ortho scale spans the wider image side: frame the data's x-y box with 40 % to spare, so that a
# volume reaching past the data shows in the image.
camera_data.ortho_scale = 1.4 * max(hi[0] - lo[0], (hi[1] - lo[1]) * WIDTH / HEIGHT)
camera_data.clip_end = 10.0 * (hi[2] - lo[2] + 1.0) + 1000.0
camera = bpy.data.objects.new("camera", camera_data)
scene.collection.objects.link(camera)
camera.location = (centre[0], centre[1], hi[2] + 5.0 * (hi[2] - lo[2] + 1.0))
camera.rotation_euler = (0.0, 0.0, 0.0)  # looking down -z, x to the right, y up
scene.camera = camera
world = bpy.data.worlds.new("world")
world.color = (0.0, 0.0, 0.0)
scene.world = world
scene.render.filepath = out_png
bpy.ops.render.render(write_still=True)

# The outline: the grid's boundary faces (each quad as two triangles) projected by the same camera and
# filled, which is the silhouette of the mesh, then dilated by DILATE pixels of tolerance.
def pixel_of(p):
    view = world_to_camera_view(scene, camera, p)
    return view.x * WIDTH, view.y * HEIGHT


def fill_triangle(a, b, c, into):
    x0, x1 = int(max(0, min(a[0], b[0], c[0]))), int(min(WIDTH - 1, max(a[0], b[0], c[0])))
    y0, y1 = int(max(0, min(a[1], b[1], c[1]))), int(min(HEIGHT - 1, max(a[1], b[1], c[1])))
    area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
    if area == 0:
        return
    for y in range(y0, y1 + 1):
        for x in range(x0, x1 + 1):
            px, py = x + 0.5, y + 0.5
            w0 = ((b[0] - px) * (c[1] - py) - (b[1] - py) * (c[0] - px)) / area
            w1 = ((c[0] - px) * (a[1] - py) - (c[1] - py) * (a[0] - px)) / area
            if w0 >= 0 and w1 >= 0 and w0 + w1 <= 1:
                into.add((x, y))


ni, nj, nk = dims
assert ni * nj * nk == len(points), (dims, len(points))
projected = [pixel_of(p) for p in points]
index = lambda i, j, k: i + ni * (j + nj * k)
silhouette = set()
for axis, (n0, n1, n2) in enumerate(((nj, nk, ni), (ni, nk, nj), (ni, nj, nk))):
    for end in (0, n2 - 1):  # the two boundary layers across this axis
        for u in range(n0 - 1):
            for v in range(n1 - 1):
                def at(du, dv):
                    c = [u + du, v + dv]
                    ijk = {0: (end, c[0], c[1]), 1: (c[0], end, c[1]), 2: (c[0], c[1], end)}[axis]
                    return projected[index(*ijk)]
                q = at(0, 0), at(1, 0), at(1, 1), at(0, 1)
                fill_triangle(q[0], q[1], q[2], silhouette)
                fill_triangle(q[0], q[2], q[3], silhouette)
outline = {(x + dx, y + dy) for (x, y) in silhouette
           for dy in range(-DILATE, DILATE + 1) for dx in range(-DILATE, DILATE + 1)
           if dx * dx + dy * dy <= DILATE * DILATE}

image = bpy.data.images.load(out_png)
pixels = list(image.pixels)  # RGBA floats, row 0 at the bottom, as world_to_camera_view's y
covered = outside = 0
for y in range(HEIGHT):
    for x in range(WIDTH):
        if pixels[4 * (y * WIDTH + x) + 3] > 0.02:
            covered += 1
            outside += (x, y) not in outline
inside_outline = sum(1 for (x, y) in outline if 0 <= x < WIDTH and 0 <= y < HEIGHT)
share = outside / max(covered, 1)
print(f"blender: {vdb}: {covered} pixels covered ({inside_outline} in the outline), {outside} outside it "
      f"({100 * share:.2f} %)")
assert covered > 0.3 * inside_outline, "the volume covers too little of the outline: not rendered?"
if expect == "inside":
    assert share <= 0.005, f"{100 * share:.2f} % of the volume's pixels lie outside the mesh's outline"
else:
    assert share > 0.05, f"the control volume stays inside the outline ({100 * share:.2f} % outside)"
print("blender: outline check passed", expect)
