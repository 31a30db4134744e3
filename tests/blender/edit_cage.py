# Run by Blender in background mode (tests/tools/test_blender.cpp):
#   blender -b --factory-startup -noaudio --python edit_cage.py -- IN.obj OUT.obj DX,DY,DZ
# What the README's Blender recipe does by hand: File > Import > Wavefront (.obj) with the
# defaults (-Z forward, Y up), move vertices only (here: vertex 0 by (DX, DY, DZ) in Blender's
# world coordinates, Z up), File > Export > Wavefront (.obj) with "Selection Only" off,
# "Triangulated Mesh" on and the import's axes.
import sys

import bpy

args = sys.argv[sys.argv.index("--") + 1:]
src, dst, delta = args[0], args[1], [float(v) for v in args[2].split(",")]

bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.wm.obj_import(filepath=src, forward_axis="NEGATIVE_Z", up_axis="Y")
objects = [o for o in bpy.context.scene.objects if o.type == "MESH"]
if len(objects) != 1:
    sys.exit("expected one mesh object after the import, got %d" % len(objects))
obj = objects[0]
# Move in world coordinates: through the object's matrix, whatever the importer put there.
world = obj.matrix_world
inverse = world.inverted()
v = obj.data.vertices[0]
moved = world @ v.co
moved.x += delta[0]
moved.y += delta[1]
moved.z += delta[2]
v.co = inverse @ moved
obj.data.update()
bpy.ops.wm.obj_export(filepath=dst, export_selected_objects=False, export_triangulated_mesh=True,
                      forward_axis="NEGATIVE_Z", up_axis="Y")
print("edit_cage.py: moved vertex 0 of %d by %s" % (len(obj.data.vertices), delta))
