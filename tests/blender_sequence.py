# Run by tests/insitu_check.sh: blender -b --factory-startup -noaudio --python tests/blender_sequence.py -- DIR N
# Imports DIR/insitu_0000.vdb .. with sequence detection, as a Blender user would, and checks that Blender
# sees one volume object holding an N-frame sequence with a density grid.
import sys

import bpy

args = sys.argv[sys.argv.index("--") + 1:]
folder, frames = args[0], int(args[1])
bpy.ops.wm.read_factory_settings(use_empty=True)
# As in the file browser: select all the numbered files; Blender detects the sequence from their names.
names = [f"insitu_{frame:04d}.vdb" for frame in range(frames)]
bpy.ops.object.volume_import(filepath=f"{folder}/{names[0]}", directory=folder,
                             files=[{"name": name} for name in names], use_sequence_detection=True)
volumes = [o for o in bpy.context.scene.objects if o.type == "VOLUME"]
assert len(volumes) == 1, f"expected one volume object, got {len(volumes)}"
volume = volumes[0].data
assert volume.is_sequence, "not imported as a sequence"
assert volume.frame_duration == frames, (volume.frame_duration, frames)
for frame in (1, frames):
    bpy.context.scene.frame_set(frame)
    volume.grids.load()
    names = [g.name for g in volume.grids]
    assert "density" in names, (frame, names)
print(f"blender: volume sequence of {volume.frame_duration} frames, grids {names}")
