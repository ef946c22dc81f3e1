# Usage: blender -b -P scripts/blender/subsurface_edge.py -- OUT.exr SAMPLES R,G,B  (radius in mm)
# A lit half-plane on a thick subsurface-scattering slab (sun from straight above, an occluder
# over x > 0 that casts a shadow but is invisible to the camera), seen from above by an
# orthographic camera: the edge response that aptk fit --model dipole --geometry edge fits.
import bpy, sys
argv = sys.argv[sys.argv.index("--") + 1:]
out, samples = argv[0], int(argv[1])
radius = tuple(float(v) for v in argv[2].split(","))
bpy.ops.wm.read_factory_settings(use_empty=True)
sc = bpy.context.scene
sc.render.engine = 'CYCLES'
sc.cycles.device = 'CPU'
sc.cycles.samples = samples
sc.cycles.use_denoising = False
sc.cycles.max_bounces = 1024
sc.render.resolution_x, sc.render.resolution_y = 200, 40
sc.render.resolution_percentage = 100
sc.render.image_settings.file_format = 'OPEN_EXR'
sc.render.image_settings.color_depth = '32'
sc.view_settings.view_transform = 'Standard'
world = bpy.data.worlds.new("black"); world.use_nodes = True
world.node_tree.nodes["Background"].inputs[1].default_value = 0; sc.world = world
bpy.ops.mesh.primitive_cube_add(size=1, location=(0, 0, -50))
slab = bpy.context.object; slab.scale = (400, 400, 100)
mat = bpy.data.materials.new("slab"); mat.use_nodes = True
p = mat.node_tree.nodes["Principled BSDF"]
p.subsurface_method = 'RANDOM_WALK'
p.inputs["Base Color"].default_value = (0.8, 0.8, 0.8, 1)
p.inputs["Subsurface"].default_value = 1.0
p.inputs["Subsurface Radius"].default_value = radius
p.inputs["Subsurface Color"].default_value = (0.8, 0.8, 0.8, 1)
p.inputs["Specular"].default_value = 0.0
p.inputs["Roughness"].default_value = 1.0
slab.data.materials.append(mat)
bpy.ops.mesh.primitive_plane_add(size=1, location=(100, 0, 0.01))
occ = bpy.context.object; occ.scale = (200, 400, 1)
occ.visible_camera = False; occ.visible_diffuse = False; occ.visible_glossy = False
black = bpy.data.materials.new("black"); black.use_nodes = True
black.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (0, 0, 0, 1)
occ.data.materials.append(black)
sun = bpy.data.lights.new("sun", 'SUN'); sun.energy = 1.0; sun.angle = 0
so = bpy.data.objects.new("sun", sun); so.location = (0, 0, 100); sc.collection.objects.link(so)
cam = bpy.data.cameras.new("cam"); cam.type = 'ORTHO'; cam.ortho_scale = 40
co = bpy.data.objects.new("cam", cam); co.location = (0, 0, 50); sc.collection.objects.link(co); sc.camera = co
sc.render.filepath = out
bpy.ops.render.render(write_still=True)
