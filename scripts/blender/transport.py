"""A projector-camera transport path-traced by Blender Cycles: one render per projector pixel
is one column of T (camera pixels x projector pixels), written as aptk's dense transport
(/transport/T, docs/file-format.md) for `aptk acquire dual --device sim:OUT.h5`.

    blender -b -P scripts/blender/transport.py -- OUT.h5 [--projector 16] [--camera 32] [--samples 64]
                                                    [--bounces 6] [--coaxial] [--colour]

The scene: a textured floor and back wall (interreflection), a glossy sphere and a box that cast
shadows, a projector (a spot light whose emission is masked to one pixel of its image plane by
shader nodes) to the camera's left. Values are linear radiance (Cycles' scene-referred output,
the mean of R, G, B), for a projector pixel of unit strength. --colour keeps R, G and B: an RGB
camera's transport, one block of camera-pixel rows per channel (/transport channels = 3), of a
red sphere, a blue box and a warm floor and wall.

--coaxial puts the projector at the camera's centre of projection, looking where it looks,
with its field of view and pixel grid (projector pixels = camera pixels): the rig of
symmetric photography and of inverse light transport, written with /transport coaxial = 1
(with --colour, one symmetric transport per channel), every pixel with all its samples.
--bounces sets Cycles' light bounces: 0 renders the direct transport alone (the ground truth
of interreflection cancellation).
"""
import math
import os
import sys
import tempfile

import bpy
import numpy as np

argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
if not argv:
    sys.exit("usage: blender -b -P transport.py -- OUT.h5 [--projector N] [--camera N] [--samples N] [--bounces N] "
             "[--coaxial] [--colour]")
out = argv[0]
opt = {"--projector": 16, "--camera": 32, "--samples": 64, "--bounces": 6}
for k in opt:
    if k in argv:
        opt[k] = int(argv[argv.index(k) + 1])
coaxial = "--coaxial" in argv
colour = "--colour" in argv
CHANNELS = 3 if colour else 1
P, C, S, BOUNCES = opt["--projector"], opt["--camera"], opt["--samples"], opt["--bounces"]
if coaxial:
    P = C  # one projector pixel per camera pixel
CAMERA_FOV = math.radians(38)
FOV = CAMERA_FOV if coaxial else math.radians(40)  # the projector's full field of view

bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
scene.render.engine = "CYCLES"
scene.cycles.device = "CPU"
scene.cycles.samples = S
scene.cycles.use_denoising = False
scene.cycles.max_bounces = BOUNCES  # 0: direct light only
if coaxial:
    # A camera pixel integrates exactly its own rays (a 1-pixel box, not the default 1.5-pixel
    # Blackman-Harris), the rays its projector pixel lights: the direct transport is diagonal.
    scene.cycles.pixel_filter_type = "BOX"
    scene.cycles.filter_width = 1.0
    # Every pixel gets all its samples: adaptive sampling (Cycles' default) stopped the faint
    # interreflection early (7.3% of the flood's light was interreflected with it, 8.0%
    # without, at 128 samples). What stays of T - T^T is the renderer's noise, 1.3% of T at
    # 128 samples and 0.6% at 1024 (bench/rendered_coaxial.py prints it); Cycles' default
    # clamp of indirect samples is kept, since without it the fireflies made that 1.5 times
    # larger (at 16 x 16 pixels and 64 samples).
    scene.cycles.use_adaptive_sampling = False
scene.cycles.seed = 1
scene.render.resolution_x = scene.render.resolution_y = C
scene.render.resolution_percentage = 100
scene.render.image_settings.file_format = "OPEN_EXR"
scene.render.image_settings.color_depth = "32"
scene.view_settings.view_transform = "Standard"
scene.display_settings.display_device = "None"
world = bpy.data.worlds.new("dark")
world.color = (0, 0, 0)
scene.world = world


def material(name, colour, roughness=0.9, checker=None):
    m = bpy.data.materials.new(name)
    m.use_nodes = True
    bsdf = m.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Roughness"].default_value = roughness
    bsdf.inputs["Specular"].default_value = 0.5 if roughness < 0.5 else 0.1
    if checker:
        tex = m.node_tree.nodes.new("ShaderNodeTexChecker")
        tex.inputs["Scale"].default_value = checker
        tex.inputs["Color1"].default_value = (*colour, 1)
        tex.inputs["Color2"].default_value = (*(0.4 * c for c in colour), 1)
        m.node_tree.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    else:
        bsdf.inputs["Base Color"].default_value = (*colour, 1)
    return m


def add(obj_op, mat, **kw):
    obj_op(**kw)
    o = bpy.context.active_object
    o.data.materials.append(mat)
    return o


add(bpy.ops.mesh.primitive_plane_add, material("floor", (0.7, 0.7, 0.65), checker=6), size=6, location=(0, 0, 0))
add(bpy.ops.mesh.primitive_plane_add, material("wall", (0.6, 0.55, 0.5), checker=4), size=6, location=(0, 1.5, 1.5),
    rotation=(math.radians(90), 0, 0))
s = add(bpy.ops.mesh.primitive_uv_sphere_add, material("sphere", (0.8, 0.3, 0.2), roughness=0.25), radius=0.45,
        location=(-0.35, 0.3, 0.45), segments=48, ring_count=24)
bpy.ops.object.shade_smooth()
add(bpy.ops.mesh.primitive_cube_add, material("box", (0.2, 0.5, 0.8)), size=0.5, location=(0.55, -0.1, 0.25),
    rotation=(0, 0, math.radians(30)))


def look_at(obj, target):
    d = np.array(target) - np.array(obj.location)
    obj.rotation_euler = (math.atan2(math.hypot(d[0], d[1]), -d[2]), 0, math.atan2(d[1], d[0]) - math.pi / 2)


bpy.ops.object.camera_add(location=(0.2, -3.2, 1.6))
cam = bpy.context.active_object
look_at(cam, (0, 0.3, 0.4))
cam.data.angle = CAMERA_FOV
scene.camera = cam

# The projector: a spot light whose emission is 1 only for rays through pixel (i, j) of its image
# plane: u = x / -z, v = y / -z in the light's frame, against the pixel's bounds.
bpy.ops.object.light_add(type="SPOT", location=tuple(cam.location) if coaxial else (-1.6, -2.4, 2.2))
proj = bpy.context.active_object
if coaxial:
    proj.rotation_euler = cam.rotation_euler.copy()  # the camera's frame: pixel (i, j) is the same ray
else:
    look_at(proj, (0, 0.3, 0.4))
proj.data.spot_size = math.radians(170)
proj.data.spot_blend = 0
proj.data.shadow_soft_size = 0
proj.data.use_nodes = True
nt = proj.data.node_tree
emission = nt.nodes["Emission"]
coord = nt.nodes.new("ShaderNodeTexCoord")
xyz = nt.nodes.new("ShaderNodeSeparateXYZ")
nt.links.new(coord.outputs["Normal"], xyz.inputs[0])
half = math.tan(FOV / 2)


def node(op, a, b=None):
    n = nt.nodes.new("ShaderNodeMath")
    n.operation = op
    for k, x in enumerate((a, b)):
        if x is None:
            continue
        if isinstance(x, (int, float)):
            n.inputs[k].default_value = x
        else:
            nt.links.new(x, n.inputs[k])
    return n.outputs[0]


minus_z = node("MULTIPLY", xyz.outputs["Z"], -1.0)
# pixel coordinates: (x / -z / half + 1) / 2 * P, rows from the top (v up in the light's frame)
px = node("MULTIPLY", node("ADD", node("DIVIDE", node("DIVIDE", xyz.outputs["X"], minus_z), half), 1.0), P / 2)
py = node("MULTIPLY", node("SUBTRACT", 1.0, node("DIVIDE", node("DIVIDE", xyz.outputs["Y"], minus_z), half)), P / 2)
sel = {}
for name in ("i", "j"):
    v = nt.nodes.new("ShaderNodeValue")
    v.label = name
    sel[name] = v
ahead = node("GREATER_THAN", minus_z, 0.0)


def inside(p, value):
    lo = node("GREATER_THAN", node("SUBTRACT", p, value.outputs[0]), -1e-6)
    hi = node("LESS_THAN", node("SUBTRACT", p, value.outputs[0]), 1.0)
    return node("MULTIPLY", lo, hi)


flood = nt.nodes.new("ShaderNodeValue")  # 1: every pixel (the floodlit frame, for checking)
mask = node("MULTIPLY", node("MULTIPLY", inside(px, sel["i"]), inside(py, sel["j"])), ahead)
inframe = node("MULTIPLY", node("MULTIPLY", node("MULTIPLY", node("GREATER_THAN", px, 0.0), node("LESS_THAN", px, P)),
                                node("MULTIPLY", node("GREATER_THAN", py, 0.0), node("LESS_THAN", py, P))), ahead)
strength = node("ADD", node("MULTIPLY", mask, node("SUBTRACT", 1.0, flood.outputs[0])),
                node("MULTIPLY", inframe, flood.outputs[0]))
nt.links.new(strength, emission.inputs["Strength"])
proj.data.energy = 400.0  # W; radiance scales linearly, aptk's exposure sets the range


def render():
    path = os.path.join(tempfile.gettempdir(), f"aptk-transport-{os.getpid()}.exr")
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(path)
    a = np.empty(C * C * 4, dtype=np.float32)
    img.pixels.foreach_get(a)
    bpy.data.images.remove(img)
    os.remove(path)
    rgb = a.reshape(C, C, 4)[::-1, :, :3]  # Blender's rows start at the bottom
    if colour:
        return np.moveaxis(rgb, 2, 0).ravel()  # planes: every R value, then G, then B
    return rgb.mean(axis=2).ravel()


T = np.zeros((CHANNELS * C * C, P * P), dtype=np.float32)
flood.outputs[0].default_value = 0.0
for j in range(P):
    for i in range(P):
        sel["i"].outputs[0].default_value = i
        sel["j"].outputs[0].default_value = j
        T[:, j * P + i] = render()
    print(f"transport: projector row {j + 1} of {P}", flush=True)
flood.outputs[0].default_value = 1.0
floodlit = render()

import h5py  # noqa: E402  (Debian's Blender runs the system Python, with h5py)

tmp = out + ".tmp"
with h5py.File(tmp, "w") as f:
    d = f.create_dataset("/transport/T", data=np.maximum(T, 0))
    d.attrs["axes"] = "camera_pixel,projector_pixel"
    g = f["/transport"]
    g.attrs["format"] = "dense"
    g.attrs["shape"] = np.array(T.shape, dtype=np.int64)
    g.attrs["projector_size"] = np.array([P, P], dtype=np.int64)
    g.attrs["camera_size"] = np.array([C, C], dtype=np.int64)
    if coaxial:
        g.attrs["coaxial"] = np.int64(1)
    g.attrs["channels"] = np.int64(CHANNELS)
    f.create_dataset("/floodlit", data=floodlit.reshape(CHANNELS, C, C) if colour else floodlit.reshape(C, C))
    f.attrs["renderer"] = (f"Blender {bpy.app.version_string} Cycles, {S} samples, {BOUNCES} bounces"
                           + (", coaxial projector" if coaxial else "") + (", RGB" if colour else ""))
os.replace(tmp, out)
sums = T.sum(axis=1)
print(f"wrote {out}: {C}x{C} camera, {P}x{P} projector; floodlit render against the sum of the columns: "
      f"{np.linalg.norm(floodlit - sums) / np.linalg.norm(floodlit):.4f} relative difference")
