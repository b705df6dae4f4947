"""Everything that talks to Blender's `bpy` module.

bpy and OpenEXR are imported on first use, so the job parser and the maths work
(and report errors) without Blender installed; the command line checks both are
there before it renders (deps.py).
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from pathlib import Path

import numpy as np

from .camera import Intrinsics, blender_intrinsics, blender_matrix
from .jobs import Material
from .sampling import HandSpec, Lighting, part_colour


def import_bpy():
    import bpy

    if bpy.app.version[:2] != (4, 2):
        print(f"asmc-render: warning: tested with bpy 4.2, found {bpy.app.version_string}", file=sys.stderr)
    return bpy


@contextlib.contextmanager
def quiet_stdout(enabled: bool):
    """Blender prints its render log on file descriptor 1; keep it off our stdout."""
    if not enabled:
        yield
        return
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


DEVICES = ("cpu", "cuda", "optix")


def denoiser_available() -> bool:
    """Whether this bpy has OpenImageDenoise (the PyPI wheels of 4.2 do, for x86-64 and arm64 CPUs)."""
    import _cycles

    return bool(getattr(_cycles, "with_openimagedenoise", False))


def use_device(bpy, device: str) -> str:
    """Point Cycles at `device` (cpu, cuda or optix) and return the scene's `cycles.device` for it.

    The GPU kinds are switched on in the Cycles preferences, which a factory reset clears:
    so this runs for every scene. No such GPU is an error, not a quiet fall back to the CPU.
    """
    if device == "cpu":
        return "CPU"
    if device not in DEVICES:
        raise RuntimeError(f"unknown device {device!r} (one of {', '.join(DEVICES)})")
    kind = device.upper()
    prefs = bpy.context.preferences.addons["cycles"].preferences
    try:
        prefs.compute_device_type = kind
    except TypeError as e:
        raise RuntimeError(f"--device {device}: this Blender has no {kind} support ({e})") from None
    prefs.refresh_devices()
    gpus = [d for d in prefs.devices if d.type == kind]
    if not gpus:
        found = ", ".join(f"{d.name} ({d.type})" for d in prefs.devices) or "none"
        raise RuntimeError(f"--device {device}: no {kind} device found (devices: {found}); use --device cpu")
    for d in prefs.devices:
        d.use = d.type == kind
    return "GPU"


# The UV map the renderer gives a textured part (render/README.md, "Materials"): STL and PLY files
# carry none. One image spans this many metres of a part's surface.
BOX_UV = "asmc_box"
PLAIN = Material()  # a part that gives no material
TEXTURE_TILE_M = 0.25


def box_uv(data) -> None:
    """A UV map of a box projection: each face takes the image from the axis its normal is
    closest to, at TEXTURE_TILE_M metres per image, in the mesh's own frame, so the image
    moves with the part. Blender's own box projection of an Image Texture would do for the
    colour, but gives no tangents, which a tangent-space normal map needs."""
    n = len(data.polygons)
    normals = np.empty(n * 3)
    data.polygons.foreach_get("normal", normals)
    starts = np.empty(n, dtype=np.int64)
    data.polygons.foreach_get("loop_start", starts)
    totals = np.empty(n, dtype=np.int64)
    data.polygons.foreach_get("loop_total", totals)
    loop_vertex = np.empty(len(data.loops), dtype=np.int64)
    data.loops.foreach_get("vertex_index", loop_vertex)
    co = np.empty(len(data.vertices) * 3)
    data.vertices.foreach_get("co", co)
    axis = np.abs(normals.reshape(-1, 3)).argmax(axis=1)
    loop_axis = np.empty(len(data.loops), dtype=np.int64)
    for a, s, t in zip(axis, starts, totals):
        loop_axis[s : s + t] = a
    p = co.reshape(-1, 3)[loop_vertex]
    # Drop the axis the face looks along: x-facing faces take (y, z), y-facing (x, z), z-facing (x, y).
    u = np.where(loop_axis == 0, p[:, 1], p[:, 0])
    v = np.where(loop_axis == 2, p[:, 1], p[:, 2])
    uv = data.uv_layers.new(name=BOX_UV)
    uv.data.foreach_set("uv", (np.stack([u, v], axis=1) / TEXTURE_TILE_M).astype(np.float32).ravel())


_IMPORTERS = {".stl": "stl_import", ".obj": "obj_import", ".ply": "ply_import"}


class Scene:
    """The Blender scene frames are rendered in: set up once, each mesh file read once, then reused frame after frame.

    A frame is `begin_frame`, the `add_part`/`add_hand`/`add_table`/`set_camera`/`set_lighting` calls of one draw,
    `end_frame`, `render`. Part objects are kept between frames (those a frame does not add are unlinked from the
    scene, so no pass sees them); hands and the table, whose shapes change every draw, are made anew with their
    meshes removed at the next `begin_frame`; camera, lights and world are kept and changed. With `persistent`,
    Cycles keeps its synced scene and BVH between renders and only updates what changed.
    """

    def __init__(
        self,
        *,
        width: int,
        height: int,
        samples: int,
        seed: int,
        threads: int,
        quiet: bool,
        denoise: bool = False,
        adaptive_threshold: float = 0.0,
        device: str = "cpu",
        persistent: bool = True,
    ):
        self.bpy = bpy = import_bpy()
        self.quiet = quiet
        with quiet_stdout(quiet):
            bpy.ops.wm.read_factory_settings(use_empty=True)
        sc = self.sc = bpy.context.scene
        sc.render.engine = "CYCLES"
        cy = sc.cycles
        cy.device = use_device(bpy, device)
        cy.samples = samples
        # Adaptive sampling stops a pixel once its noise is under the threshold: the flat
        # background film and the parts' flat faces converge after a few samples.
        cy.use_adaptive_sampling = adaptive_threshold > 0
        if adaptive_threshold > 0:
            cy.adaptive_threshold = adaptive_threshold
            cy.adaptive_min_samples = 0  # Cycles' own choice for the threshold
        # The denoiser works on the Combined pass only (guided by albedo and normal); the
        # object-index pass the labels come from is written by the first sample and never denoised.
        cy.use_denoising = denoise
        if denoise:
            cy.denoiser = "OPENIMAGEDENOISE"
            cy.denoising_input_passes = "RGB_ALBEDO_NORMAL"
            # ACCURATE denoises the albedo and normal guides first: on a 2-core CPU that costs more than the
            # render itself at 512x512 (measured: +11 s a frame); the guides of opaque, diffuse parts are clean.
            cy.denoising_prefilter = "FAST"
            # OIDN's fast model: at 512x512 and 4 samples 1.6 s a frame cheaper than HIGH and within 0.5 dB of it.
            cy.denoising_quality = "FAST"
            cy.denoising_use_gpu = device != "cpu"
        cy.seed = seed % (2**31)
        cy.max_bounces = 4
        cy.diffuse_bounces = 2
        cy.glossy_bounces = 2
        cy.transmission_bounces = 2
        cy.transparent_max_bounces = 4
        # At a few samples per pixel, bright indirect paths would stay as white speckles.
        cy.sample_clamp_direct = 3.0
        cy.sample_clamp_indirect = 2.0
        cy.blur_glossy = 1.0
        cy.caustics_reflective = False
        cy.caustics_refractive = False
        self.set_size(width, height)
        sc.render.resolution_percentage = 100
        sc.render.film_transparent = True
        sc.render.use_persistent_data = persistent
        if threads > 0:
            sc.render.threads_mode = "FIXED"
            sc.render.threads = threads
        vl = sc.view_layers[0]
        vl.use_pass_object_index = True
        settings = sc.render.image_settings
        settings.file_format = "OPEN_EXR_MULTILAYER"
        settings.color_depth = "32"
        # The EXR lives only until it is read back: compressing it cost 4 times its writing and reading (512x512).
        settings.exr_codec = "NONE"
        self._mesh_cache: dict[Path, list[tuple[object, np.ndarray]]] = {}
        self._materials: dict[tuple[str, Material], object] = {}
        self._ours: set = set()  # imported meshes that came without a material: add_part gives them a look
        self._parts: dict[tuple[str, Path, int], object] = {}  # (instance, file, piece) -> its object
        self._linked: set[tuple[str, Path, int]] = set()
        self._camera = None
        self._lights: dict[str, object] = {}
        self.load_s = 0.0  # seconds spent reading mesh files, for the report's timing
        self._frame_objects: list = []
        self._frame_parts: set[tuple[str, Path, int]] = set()
        self._frame_looks: set[tuple[str, Material]] = set()
        self._frame_meshes: set = set()

    def set_size(self, width: int, height: int) -> None:
        self.sc.render.resolution_x = width
        self.sc.render.resolution_y = height

    def begin_frame(self) -> None:
        """Remove the last frame's hands and table (objects and meshes) and forget which parts and looks it set."""
        bpy = self.bpy
        for o in self._frame_objects:
            me = o.data
            bpy.data.objects.remove(o)
            bpy.data.meshes.remove(me)
        self._frame_objects = []
        self._frame_parts = set()
        self._frame_looks = set()
        self._frame_meshes = set()

    def end_frame(self) -> None:
        """Unlink the parts of earlier frames that this one did not add: out of the scene, they are in no pass."""
        for key in self._linked - self._frame_parts:
            self.sc.collection.objects.unlink(self._parts[key])
        self._linked &= self._frame_parts

    def counts(self) -> dict[str, int]:
        """How many of each kind of datablock Blender holds: flat from frame to frame when nothing leaks."""
        data = self.bpy.data
        return {
            kind: len(getattr(data, kind))
            for kind in ("objects", "meshes", "materials", "cameras", "lights", "worlds", "images")
        }

    def set_seed(self, seed: int) -> None:
        """Cycles' own noise pattern: each draw of a job gets its own."""
        self.sc.cycles.seed = seed % (2**31)

    # -- objects ---------------------------------------------------------

    def _import(self, path: Path) -> list[tuple[object, np.ndarray]]:
        """Meshes of a file with the matrix the importer gave each (file coordinates, metres)."""
        if path in self._mesh_cache:
            return self._mesh_cache[path]
        bpy = self.bpy
        t = time.monotonic()
        before = set(bpy.data.objects)
        op = getattr(bpy.ops.wm, _IMPORTERS[path.suffix.lower()])
        # Forward +y and up +z is Blender's own frame: the coordinates stay as written.
        with quiet_stdout(self.quiet):
            result = op(filepath=str(path), forward_axis="Y", up_axis="Z", global_scale=1.0)
        new = sorted((o for o in bpy.data.objects if o not in before and o.type == "MESH"), key=lambda o: o.name)
        if "FINISHED" not in result or not new or not any(len(o.data.vertices) for o in new):
            raise RuntimeError(f"could not read a mesh from {path}")
        items = []
        for o in new:
            items.append((o.data, np.array(o.matrix_world)))
            if not o.data.materials:
                self._ours.add(o.data)
            bpy.data.objects.remove(o)
        self._mesh_cache[path] = items
        self.load_s += time.monotonic() - t
        return items

    def mesh_vertices(self, path: Path) -> np.ndarray:
        """All vertices of a mesh file, in its own frame (metres)."""
        out = []
        for data, m in self._import(path):
            co = np.empty(len(data.vertices) * 3)
            data.vertices.foreach_get("co", co)
            co = co.reshape(-1, 3)
            out.append(co @ m[:3, :3].T + m[:3, 3])
        return np.concatenate(out)

    def material(self, key: str, colour, roughness: float, look: Material = PLAIN):
        """The material of parts that share `key` and `look`, made once: a Principled BSDF of the look's colour
        (else `colour`), its texture (tinted by the look's colour) and normal map read through the mesh's
        box-projected UV map; in each frame it takes the colour and roughness it is first asked with."""
        mat = self._materials.get((key, look))
        if mat is None:
            bpy = self.bpy
            mat = bpy.data.materials.new(f"mat:{key}")
            mat.use_nodes = True
            nodes, links = mat.node_tree.nodes, mat.node_tree.links
            bsdf = nodes["Principled BSDF"]
            if look.texture is not None:
                tex = self._image_node(nodes, look.texture, "sRGB")
                if look.colour is None:
                    links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
                else:
                    tint = nodes.new("ShaderNodeMixRGB")
                    tint.blend_type = "MULTIPLY"
                    tint.inputs["Fac"].default_value = 1.0
                    tint.inputs["Color2"].default_value = (*look.colour, 1.0)
                    links.new(tex.outputs["Color"], tint.inputs["Color1"])
                    links.new(tint.outputs["Color"], bsdf.inputs["Base Color"])
            if look.normal_map is not None:
                tex = self._image_node(nodes, look.normal_map, "Non-Color")
                normal = nodes.new("ShaderNodeNormalMap")
                normal.uv_map = BOX_UV
                links.new(tex.outputs["Color"], normal.inputs["Color"])
                links.new(normal.outputs["Normal"], bsdf.inputs["Normal"])
            self._materials[(key, look)] = mat
        if (key, look) not in self._frame_looks:
            self._frame_looks.add((key, look))
            bsdf = mat.node_tree.nodes["Principled BSDF"]
            bsdf.inputs["Base Color"].default_value = (*(look.colour or colour), 1.0)
            bsdf.inputs["Roughness"].default_value = roughness
        return mat

    def _image_node(self, nodes, path: Path, colour_space: str):
        node = nodes.new("ShaderNodeTexImage")
        node.image = self.bpy.data.images.load(str(path), check_existing=True)
        node.image.colorspace_settings.name = colour_space
        uv = nodes.new("ShaderNodeUVMap")
        uv.uv_map = BOX_UV
        node.id_data.links.new(uv.outputs["UV"], node.inputs["Vector"])
        return node

    def add_part(
        self,
        name: str,
        path: Path,
        world_pose: np.ndarray,
        pass_index: int,
        look_key: str,
        roughness: float,
        look: Material = PLAIN,
    ) -> None:
        for i, (data, m) in enumerate(self._import(path)):
            key = (name, path, i)
            o = self._parts.get(key)
            if o is None:
                o = self._parts[key] = self.bpy.data.objects.new(f"{name}#{i}", data)
            if key not in self._linked:
                self.sc.collection.objects.link(o)
                self._linked.add(key)
            self._frame_parts.add(key)
            o.matrix_world = _mat(world_pose @ m)
            o.pass_index = pass_index
            # The first instance of a mesh in the frame gives it its look, as in a scene built for the frame alone.
            if data in self._ours and data not in self._frame_meshes:
                self._frame_meshes.add(data)
                if (look.texture or look.normal_map) and BOX_UV not in data.uv_layers:
                    box_uv(data)
                mat = self.material(look_key, part_colour(look_key), roughness, look)
                if not data.materials:
                    data.materials.append(mat)
                elif data.materials[0] != mat:
                    data.materials[0] = mat

    def add_mesh(self, name: str, verts: np.ndarray, faces, colour, pass_index: int, smooth: bool = True):
        bpy = self.bpy
        me = bpy.data.meshes.new(name)
        me.from_pydata([tuple(v) for v in verts.tolist()], [], [tuple(f) for f in faces])
        me.update()
        if smooth:
            me.shade_smooth()
        me.materials.append(self.material(f"{name}:colour", colour, 0.6))
        o = bpy.data.objects.new(name, me)
        self.sc.collection.objects.link(o)
        o.pass_index = pass_index
        self._frame_objects.append(o)
        return o

    def add_hand(self, name: str, spec: HandSpec, pass_index: int) -> None:
        from .shapes import hand_mesh

        verts, faces = hand_mesh(spec)
        self.add_mesh(name, verts, faces, spec.colour, pass_index)

    def add_table(self, center: np.ndarray, ground_z: float, size: float) -> None:
        """An invisible table that only catches the parts' shadows."""
        h = size / 2
        c = center
        verts = np.array(
            [
                [c[0] - h, c[1] - h, ground_z],
                [c[0] + h, c[1] - h, ground_z],
                [c[0] + h, c[1] + h, ground_z],
                [c[0] - h, c[1] + h, ground_z],
            ]
        )
        table = self.add_mesh("table", verts, [(0, 1, 2, 3)], (0.5, 0.5, 0.5), 0, smooth=False)
        table.is_shadow_catcher = True

    # -- camera and light ------------------------------------------------

    def set_camera(self, k: Intrinsics, world_from_cam_cv: np.ndarray, clip_start: float, clip_end: float) -> None:
        bpy = self.bpy
        b = blender_intrinsics(k)
        if self._camera is None:
            self._camera = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
            self.sc.collection.objects.link(self._camera)
            self.sc.camera = self._camera
        cam = self._camera.data
        cam.sensor_fit = b.sensor_fit
        cam.sensor_width = b.sensor_width
        cam.lens_unit = "MILLIMETERS"
        cam.lens = b.lens
        cam.shift_x = b.shift_x
        cam.shift_y = b.shift_y
        cam.clip_start = clip_start
        cam.clip_end = clip_end
        self.sc.render.pixel_aspect_x = b.pixel_aspect_x
        self.sc.render.pixel_aspect_y = b.pixel_aspect_y
        self._camera.matrix_world = _mat(blender_matrix(world_from_cam_cv))

    def set_lighting(self, lighting: Lighting) -> None:
        bpy = self.bpy
        from mathutils import Vector

        for name, light in (("key", lighting.key), ("fill", lighting.fill)):
            o = self._lights.get(name)
            if o is None:
                o = self._lights[name] = bpy.data.objects.new(name, bpy.data.lights.new(name, type="SUN"))
                self.sc.collection.objects.link(o)
            data = o.data
            data.energy = light.strength
            data.color = light.colour
            data.angle = np.radians(light.angle_deg)
            # A sun shines along its local -z.
            o.rotation_mode = "QUATERNION"
            o.rotation_quaternion = Vector(tuple(light.direction)).to_track_quat("Z", "Y")
        if self.sc.world is None:
            self.sc.world = bpy.data.worlds.new("world")
            self.sc.world.use_nodes = True
        bg = self.sc.world.node_tree.nodes["Background"]
        bg.inputs["Color"].default_value = (*lighting.ambient, 1.0)
        bg.inputs["Strength"].default_value = 1.0

    def load_image(self, path: Path) -> np.ndarray:
        """An image file as display-referred RGB floats, rows top to bottom."""
        img = self.bpy.data.images.load(str(path), check_existing=False)
        try:
            w, h = img.size
            if w == 0 or h == 0:
                raise RuntimeError(f"cannot read background image {path}")
            px = np.empty(w * h * 4, dtype=np.float32)
            img.pixels.foreach_get(px)
            px = px.reshape(h, w, 4)[::-1, :, :3]
            if img.is_float:  # float images are stored linear: bring them to display values
                from .imageio import linear_to_srgb

                px = linear_to_srgb(px)
            return np.ascontiguousarray(px, dtype=np.float64)
        finally:
            self.bpy.data.images.remove(img)

    # -- rendering -------------------------------------------------------

    def render(self, exr_path: Path) -> tuple[np.ndarray, np.ndarray, dict[str, float]]:
        """Render to a multilayer EXR; return premultiplied linear RGBA, the object-index pass and where the time went.

        The split comes from the times of Cycles' progress messages: `sync_s` until its first sample (Blender's
        depsgraph, Cycles' scene sync, BVH and kernels), `sample_s` from there to "Finished" (path tracing and
        the denoiser, which Cycles reports no message of its own for), `exr_write_s` from there to the call's
        end (Blender writing the EXR), and `exr_read_s` reading it back.
        """
        bpy = self.bpy
        marks: dict[str, float] = {}

        def progress(text, *_):
            if "| Sample " in text:
                marks.setdefault("sample", time.monotonic())
            elif "| Finished" in text:
                marks["finished"] = time.monotonic()

        self.sc.render.filepath = str(exr_path)
        bpy.app.handlers.render_stats.append(progress)
        t0 = time.monotonic()
        try:
            with quiet_stdout(self.quiet):
                bpy.ops.render.render(write_still=True)
        finally:
            bpy.app.handlers.render_stats.remove(progress)
        t1 = time.monotonic()
        rgba, index = read_exr(exr_path)
        sample = marks.get("sample", t0)
        finished = marks.get("finished", t1)
        timing = {
            "sync_s": sample - t0,
            "sample_s": finished - sample,
            "exr_write_s": t1 - finished,
            "exr_read_s": time.monotonic() - t1,
        }
        return rgba, index, timing


def read_exr(path: Path) -> tuple[np.ndarray, np.ndarray]:
    import OpenEXR

    with OpenEXR.File(str(path), separate_channels=True) as f:
        ch = f.channels()

        def get(suffix: str) -> np.ndarray:
            names = [n for n in ch if n.endswith(suffix)]
            if len(names) != 1:
                raise RuntimeError(f"{path}: expected one channel *{suffix}, found {sorted(ch)}")
            return np.asarray(ch[names[0]].pixels, dtype=np.float32)

        rgba = np.stack([get(".Combined." + c) for c in "RGBA"], axis=-1)
        index = get(".IndexOB.X")
    return rgba, index


def _mat(m: np.ndarray):
    from mathutils import Matrix

    return Matrix([list(map(float, row)) for row in m])
