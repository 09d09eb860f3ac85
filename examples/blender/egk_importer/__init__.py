# Blender add-on: File > Import > Irregular volume (egk).
#
# Reads a PLOT3D, VTK or CSV file (and a PLOT3D q file) with the egk Python package, fits the kernels in
# Blender's own Python, writes the field as an OpenVDB file and brings it in as a Volume object with a
# density material ready to render; optionally the kernels' ellipsoids as a mesh coloured by value.
# The egk package must be importable from Blender's Python (installed with `cmake --install`, or its
# folder given in the add-on's preferences): docs/blender.md.
import os
import sys
import tempfile

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, StringProperty
from bpy_extras.io_utils import ImportHelper

bl_info = {
    "name": "Irregular volume (egk)",
    "author": "egk",
    "version": (0, 3, 0),
    "blender": (3, 4, 0),
    "location": "File > Import > Irregular volume (egk)",
    "description": "Fit elliptical Gaussian kernels to a curvilinear grid, mesh or point cloud and import "
    "the field as a volume",
    "category": "Import-Export",
}


class EgkPreferences(bpy.types.AddonPreferences):
    bl_idname = __name__

    package_folder: StringProperty(
        name="egk Python package folder",
        description="Folder that holds the egk package (empty: Blender's Python finds it, e.g. after "
        "cmake --install to /usr/local)",
        subtype="DIR_PATH",
        default="",
    )

    def draw(self, context):
        self.layout.prop(self, "package_folder")


def import_egk(context):
    """The egk package, from the preferences' folder first."""
    folder = context.preferences.addons[__name__].preferences.package_folder
    if folder and folder not in sys.path:
        sys.path.insert(0, bpy.path.abspath(folder))
    import egk  # noqa: E402  (found only at run time)

    return egk


def density_material(name, low, high):
    """A Principled Volume whose density is the field's 'density' grid mapped from [low, high] to [0, 1]."""
    material = bpy.data.materials.new(name)
    material.use_nodes = True
    nodes, links = material.node_tree.nodes, material.node_tree.links
    nodes.clear()
    output = nodes.new("ShaderNodeOutputMaterial")
    volume = nodes.new("ShaderNodeVolumePrincipled")
    attribute = nodes.new("ShaderNodeAttribute")
    attribute.attribute_name = "density"
    ramp = nodes.new("ShaderNodeMapRange")
    ramp.inputs["From Min"].default_value = low
    ramp.inputs["From Max"].default_value = high if high > low else low + 1.0
    colours = nodes.new("ShaderNodeValToRGB")  # a viridis-like ramp: dark blue to yellow
    colours.color_ramp.elements[0].color = (0.02, 0.0, 0.08, 1.0)
    colours.color_ramp.elements[1].color = (0.99, 0.91, 0.14, 1.0)
    links.new(attribute.outputs["Fac"], ramp.inputs["Value"])
    links.new(ramp.outputs["Result"], colours.inputs["Fac"])
    links.new(ramp.outputs["Result"], volume.inputs["Density"])
    links.new(colours.outputs["Color"], volume.inputs["Color"])
    # The field also glows in its colour, so that it shows without lights set up.
    links.new(colours.outputs["Color"], volume.inputs["Emission Color"])
    links.new(ramp.outputs["Result"], volume.inputs["Emission Strength"])
    links.new(volume.outputs["Volume"], output.inputs["Volume"])
    return material


class ImportIrregularVolume(bpy.types.Operator, ImportHelper):
    """Fit elliptical Gaussian kernels to irregular volume data (egk) and import the field as a volume"""

    bl_idname = "import_scene.egk"
    bl_label = "Import Irregular Volume (egk)"
    bl_options = {"REGISTER", "UNDO"}

    filter_glob: StringProperty(default="*.bin;*.xyz;*.x;*.p3d;*.vtk;*.vtu;*.vts;*.csv;*.txt", options={"HIDDEN"})
    q_path: StringProperty(name="q file", description="PLOT3D solution file with the values", subtype="FILE_PATH")
    variable: StringProperty(name="Variable", description="Which scalar (PLOT3D density, energy, ...; a CSV column)")
    method: EnumProperty(
        name="Shapes",
        items=[
            ("default", "Default", "egk's default shapes (what egk fit uses without --method)"),
            ("lm", "LM", "Levenberg-Marquardt shape fit of the kernels' energy"),
            ("praxis", "PRAXIS", "Brent's PRAXIS shape fit"),
            ("pca", "PCA", "Principal axes of the neighbours, no fit"),
            ("isotropic", "Isotropic", "Spheres"),
        ],
        default="default",
    )
    ghosts: BoolProperty(name="Ghosts", description="Mirrored ghost points at the boundary", default=True)
    voxel_size: FloatProperty(
        name="Voxel size", description="0: the longest side of the data / 256", default=0.0, min=0.0
    )
    inside_only: BoolProperty(
        name="Inside only", description="Only voxels inside the mesh (the volume looks like the data)", default=True
    )
    ellipsoids: BoolProperty(name="Ellipsoids", description="Also import the kernels' ellipsoids coloured by value")
    vdb_folder: StringProperty(
        name="VDB folder", description="Where the VDB is written (empty: a new temporary folder)", subtype="DIR_PATH"
    )

    def draw(self, context):
        layout = self.layout
        for name in ("q_path", "variable", "method", "ghosts", "voxel_size", "inside_only", "ellipsoids", "vdb_folder"):
            layout.prop(self, name)

    def execute(self, context):
        try:
            egk = import_egk(context)
        except ImportError as error:
            self.report({"ERROR"}, f"the egk Python package is not importable ({error}): see docs/blender.md")
            return {"CANCELLED"}
        try:
            self.fit_and_import(context, egk)
        except egk.Error as error:
            self.report({"ERROR"}, f"egk: {error}")
            return {"CANCELLED"}
        return {"FINISHED"}

    def fit_and_import(self, context, egk):
        data = egk.read(self.filepath, q=self.q_path or None, variable=self.variable or None)
        options = {"ghosts": self.ghosts}
        if self.method != "default":
            options["method"] = self.method
        ensemble = egk.fit(data, **options)
        stem = os.path.splitext(os.path.basename(self.filepath))[0]
        folder = bpy.path.abspath(self.vdb_folder) if self.vdb_folder else tempfile.mkdtemp(prefix="egk_")
        vdb_path = os.path.join(folder, stem + ".vdb")
        ensemble.export(vdb_path, voxel_size=self.voxel_size, inside_only=self.inside_only)
        glb_path = os.path.join(folder, stem + ".glb")
        if self.ellipsoids:  # written before anything enters the scene, so that a failure adds nothing
            ensemble.export(glb_path)
        bpy.ops.object.volume_import(filepath=vdb_path, align="WORLD", location=(0.0, 0.0, 0.0))
        volume = context.active_object
        volume.name = stem
        values = ensemble.values
        volume.data.materials.append(density_material(stem + " density", float(values.min()), float(values.max())))
        if self.ellipsoids:
            # Blender 3.4 with Debian's numpy: the importer's default shading 'NORMALS' fails.
            bpy.ops.import_scene.gltf(filepath=glb_path, import_shading="SMOOTH")
        self.report({"INFO"}, f"egk: {len(ensemble)} kernels, {vdb_path}")


def menu_entry(self, context):
    self.layout.operator(ImportIrregularVolume.bl_idname, text="Irregular volume (egk)")


classes = (EgkPreferences, ImportIrregularVolume)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.TOPBAR_MT_file_import.append(menu_entry)


def unregister():
    bpy.types.TOPBAR_MT_file_import.remove(menu_entry)
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
