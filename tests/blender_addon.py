# Run by tests/blender_addon_check.sh inside Debian's Blender 3.4:
#   blender -b --factory-startup -noaudio --python tests/blender_addon.py -- \
#       ADDON.zip PACKAGE_FOLDER XYZ Q OUT.png KERNELS
# Installs and enables the add-on the way a user does (Preferences > Add-ons > Install), runs
# File > Import > Irregular volume (egk) on the data, checks the objects and grids it made, renders a small
# Cycles image and checks that the volume covers pixels that differ from the background.
import os
import sys

import bpy
import numpy

args = sys.argv[sys.argv.index("--") + 1:]
addon_zip, package_folder, xyz, q, out_png, expected_kernels = args[0], args[1], args[2], args[3], args[4], int(args[5])

bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.preferences.addon_install(filepath=addon_zip, overwrite=True)
bpy.ops.preferences.addon_enable(module="egk_importer")
bpy.context.preferences.addons["egk_importer"].preferences.package_folder = package_folder
assert hasattr(bpy.ops.import_scene, "egk"), "the add-on did not register its operator"
menu = [f for f in bpy.types.TOPBAR_MT_file_import._dyn_ui_initialize() if getattr(f, "__module__", "") == "egk_importer"]
assert menu, "File > Import has no egk entry"

vdb_folder = os.path.dirname(os.path.abspath(out_png))
result = bpy.ops.import_scene.egk(filepath=xyz, q_path=q, ellipsoids=True, vdb_folder=vdb_folder)
assert result == {"FINISHED"}, result

volumes = [o for o in bpy.context.scene.objects if o.type == "VOLUME"]
meshes = [o for o in bpy.context.scene.objects if o.type == "MESH"]
assert len(volumes) == 1, f"expected one volume object, got {len(volumes)}"
assert len(meshes) == 1, f"expected one ellipsoid mesh, got {len(meshes)}"
volume = volumes[0].data
volume.grids.load()
grids = {g.name: g for g in volume.grids}
assert "density" in grids and "weight" in grids, list(grids)
assert volume.materials and volume.materials[0].use_nodes, "the volume has no density material"
nodes = [n.bl_idname for n in volume.materials[0].node_tree.nodes]
assert "ShaderNodeVolumePrincipled" in nodes, nodes
# 42 vertices per low-poly ellipsoid (the glb exporter's default UV sphere): one per kernel
vertices = len(meshes[0].data.vertices)
assert vertices == 42 * expected_kernels, (vertices, expected_kernels)
assert volume.filepath and os.path.dirname(bpy.path.abspath(volume.filepath)) == vdb_folder, volume.filepath
print("blender: add-on made", volumes[0].name, "grids", sorted(grids), "and", vertices // 42, "ellipsoids")

# Render the volume alone, from outside its bounding box, on a black world.
meshes[0].hide_render = True
scene = bpy.context.scene
scene.render.engine = "CYCLES"
scene.cycles.device = "CPU"
scene.cycles.samples = 8
scene.cycles.use_denoising = False  # Debian builds Blender without OpenImageDenoise
scene.render.resolution_x, scene.render.resolution_y = 160, 120
scene.render.resolution_percentage = 100
import mathutils  # noqa: E402

corners = [volumes[0].matrix_world @ mathutils.Vector(c) for c in volumes[0].bound_box]
lo = [min(c[i] for c in corners) for i in range(3)]
hi = [max(c[i] for c in corners) for i in range(3)]
centre = mathutils.Vector([(a + b) / 2 for a, b in zip(lo, hi)])
size = max(b - a for a, b in zip(lo, hi))
assert size > 0, (lo, hi)
camera = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
scene.collection.objects.link(camera)
camera.location = centre + mathutils.Vector((1.2 * size, -1.6 * size, 1.0 * size))
camera.rotation_euler = (centre - camera.location).to_track_quat("-Z", "Y").to_euler()
scene.camera = camera
light = bpy.data.objects.new("sun", bpy.data.lights.new("sun", type="SUN"))
light.data.energy = 3.0
scene.collection.objects.link(light)
world = bpy.data.worlds.new("world")
world.color = (0.0, 0.0, 0.0)
scene.world = world
scene.render.filepath = out_png
bpy.ops.render.render(write_still=True)
image = bpy.data.images.load(out_png)
pixels = numpy.array(image.pixels[:]).reshape(-1, 4)
lit = int((pixels[:, :3].max(axis=1) > 0.02).sum())
print("blender: rendered", out_png, lit, "of", len(pixels), "pixels show the volume")
assert lit > 0.02 * len(pixels), f"only {lit} of {len(pixels)} pixels differ from the background"
