# Run by tests/blender_check.sh: blender -b --factory-startup -noaudio --python tests/blender_import.py -- \
#     KERNELS.glb VOLUME.vdb OUT.png lo_x lo_y lo_z hi_x hi_y hi_z reach
# Imports egk's glb and vdb the way a Blender user would, checks what arrived, renders a small Cycles image.
import sys

import bpy
import mathutils

args = sys.argv[sys.argv.index("--") + 1:]
glb, vdb, out_png = args[0], args[1], args[2]
lo = [float(v) for v in args[3:6]]
hi = [float(v) for v in args[6:9]]
reach = float(args[9])

bpy.ops.wm.read_factory_settings(use_empty=True)
# Blender 3.4 on Debian 12: the default import_shading='NORMALS' fails (np.bool with Debian's numpy).
bpy.ops.import_scene.gltf(filepath=glb, import_shading="SMOOTH")
meshes = [o for o in bpy.context.scene.objects if o.type == "MESH"]
assert len(meshes) == 1, f"expected one mesh object, got {len(meshes)}"
mesh = meshes[0]
corners = [mesh.matrix_world @ mathutils.Vector(c) for c in mesh.bound_box]
got_lo = [min(c[i] for c in corners) for i in range(3)]
got_hi = [max(c[i] for c in corners) for i in range(3)]
# egk writes its (x, y, z) as glTF (x, z, -y); the importer maps that back to (x, y, z).
want_lo, want_hi = lo, hi
tolerance = 1e-3 * max(h - l for l, h in zip(lo, hi))
for axis in range(3):
    assert want_lo[axis] - reach - tolerance <= got_lo[axis] <= want_lo[axis] + tolerance, ("lo", axis, got_lo, want_lo)
    assert want_hi[axis] - tolerance <= got_hi[axis] <= want_hi[axis] + reach + tolerance, ("hi", axis, got_hi, want_hi)

# COLOR_0 (normalised unsigned bytes) arrives as a colour attribute spanning the colour map: viridis' dark
# blue end (linear green < 0.01) and its yellow end (linear red > 0.9) are both present.
colours = mesh.data.color_attributes
assert len(colours) >= 1, "no colour attribute imported"
values = [tuple(c.color) for c in colours[0].data]
assert min(v[1] for v in values) < 0.01 and max(v[0] for v in values) > 0.9, (min(values), max(values))
print("blender: colour attribute", colours[0].name, colours[0].domain, len(values), "entries")

bpy.ops.object.volume_import(filepath=vdb)
volumes = [o for o in bpy.context.scene.objects if o.type == "VOLUME"]
assert len(volumes) == 1, f"expected one volume object, got {len(volumes)}"
volume = volumes[0].data
volume.grids.load()
names = [g.name for g in volume.grids]
assert "density" in names and "weight" in names, names
print("blender: mesh bbox", got_lo, got_hi, "volume grids", names)

# A small Cycles CPU render of both, from a camera that frames the data.
scene = bpy.context.scene
scene.render.engine = "CYCLES"
scene.cycles.device = "CPU"
scene.cycles.samples = 8
scene.cycles.use_denoising = False  # Debian builds Blender without OpenImageDenoise
scene.render.resolution_x, scene.render.resolution_y = 320, 240
scene.render.resolution_percentage = 100
centre = mathutils.Vector([(a + b) / 2 for a, b in zip(got_lo, got_hi)])
size = max(b - a for a, b in zip(got_lo, got_hi))
camera_data = bpy.data.cameras.new("camera")
camera = bpy.data.objects.new("camera", camera_data)
scene.collection.objects.link(camera)
camera.location = centre + mathutils.Vector((1.2 * size, -1.6 * size, 1.0 * size))
camera.rotation_euler = (centre - camera.location).to_track_quat("-Z", "Y").to_euler()
scene.camera = camera
light_data = bpy.data.lights.new("sun", type="SUN")
light_data.energy = 3.0
light = bpy.data.objects.new("sun", light_data)
light.rotation_euler = (0.6, 0.2, 0.8)
scene.collection.objects.link(light)
world = bpy.data.worlds.new("world")
world.color = (0.05, 0.05, 0.05)
scene.world = world
scene.render.filepath = out_png
bpy.ops.render.render(write_still=True)
print("blender: rendered", out_png)
