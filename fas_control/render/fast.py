"""The renderer's own GL path: the face scene drawn with one draw call a frame, no pyrender per frame.

Why (llvmpipe, 2 cores, 30k vertices at 512x512): the skin's triangles cover ~2 pixels each, so
per-pixel lighting shades whole 4x4 blocks per tiny triangle; lighting per vertex (the same
metallic-roughness maths, then interpolating the colour) costs ~1.5 ms in the vertex stage and
takes the fragment stage from ~25 ms to ~1 ms, with no visible difference at that triangle size.
Everything that never changes (camera, lights, materials, static parts) goes once into the skin
program's uniforms, static buffers and a backdrop image of the static parts; a frame is one
glBufferSubData (positions + normals), a blit of the backdrop, one draw and one glReadPixels
(GL_RGB, rows already top-down) into the returned array.

Create, use and delete a `FaceDraw` with its GL context current, on one thread.
"""
from __future__ import annotations

import ctypes

import numpy as np

LIGHTING = ("vertex", "pixel")
Y_FOV_OUTLINE = np.radians(24.0)  # scene.Y_FOV: the camera's field of view at zoom 1
WIDENED = 1.6  # the outline's field of view (tangent) over the camera's at zoom 1

SHADINGS = ("skin", "pbr")

# The lighting, as a function either stage can call. "pbr" (no SKIN_SHADING): the metallic-roughness
# BRDF of pyrender's shaders (GGX + Smith + Schlick, directional lights), one material per mesh.
# "skin" (SKIN_SHADING): the same specular lobe with a per-vertex material (roughness, specular,
# scatter, direct light) and a wrapped diffuse whose wrap is widest in red, so light bleeds past
# the terminator warm red as it does through skin (a cheap subsurface look; not for lights from
# behind the head, whose wrap would redden the silhouette); wet parts (lips,
# tongue, eyes) get a low roughness and a high specular.
_SHADE = """
uniform vec3 light_direction[N_LIGHTS];  // the way each light travels, unit
uniform vec3 light_radiance[N_LIGHTS];   // colour * intensity
uniform vec3 cam_pos;
uniform vec3 ambient_light;
uniform vec4 base_color_factor;
uniform float metallic_factor;
uniform float roughness_factor;
uniform float mouth_light;  // 0 (lips closed) .. 1 (open): the light reaching inside the mouth
const float PI = 3.141592653589793;
const vec3 SCATTER_WRAP = vec3(0.50, 0.20, 0.10);  // diffuse wrap per channel at scatter 1

vec3 shade(vec3 position, vec3 normal, vec4 color_multiplier, vec4 material)
{
    vec4 base = base_color_factor * color_multiplier;
#ifdef SKIN_SHADING
    float roughness = clamp(material.x, 0.04, 1.0);
    vec3 c_diff = base.rgb * 0.96;
    vec3 f0 = vec3(0.04 * material.y);
    vec3 wrap = material.z * SCATTER_WRAP;
    float inside = material.w < 0.0 ? mouth_light : 1.0;  // teeth and tongue: lit as the lips part
    vec3 direct = vec3(abs(material.w) * inside);
#else
    float roughness = clamp(roughness_factor, 0.04, 1.0);
    float metallic = clamp(metallic_factor, 0.0, 1.0);
    vec3 c_diff = base.rgb * 0.96 * (1.0 - metallic);
    vec3 f0 = mix(vec3(0.04), base.rgb, metallic);
#endif
    float a2 = roughness * roughness * roughness * roughness;
    float k = (roughness + 1.0) * (roughness + 1.0) / 8.0;
    vec3 n = normal * inversesqrt(max(dot(normal, normal), 1e-30));  // area sums: not unit
    vec3 v = normalize(cam_pos - position);
    float nv = clamp(abs(dot(n, v)), 0.001, 1.0);
    float g_view = nv / (nv * (1.0 - k) + k);
    vec3 color = base.rgb * ambient_light;
#ifdef SKIN_SHADING
    color *= inside;
#endif
    for (int i = 0; i < N_LIGHTS; i++) {
        vec3 l = -light_direction[i];
        vec3 h = normalize(l + v);
        float nl_signed = dot(n, l);
        float nl = clamp(nl_signed, 0.001, 1.0);
        float nh = clamp(dot(n, h), 0.0, 1.0);
        float vh = clamp(dot(v, h), 0.0, 1.0);
        float m = 1.0 - vh;
        float m2 = m * m;
        vec3 fresnel = f0 + (1.0 - f0) * (m2 * m2 * m);  // pow(m, 5) without exp/log
        float d = nh * nh * (a2 - 1.0) + 1.0;
        float distribution = a2 / (PI * d * d);
        float g = g_view * nl / (nl * (1.0 - k) + k);
        vec3 specular = fresnel * g * distribution / (4.0 * nl * nv + 0.001);
#ifdef SKIN_SHADING
        // light from behind the head (the rim) gets no wrap: at the silhouette, where it grazes
        // the skin, its wrap would paint a red band along the face's edge
        vec3 w = wrap * smoothstep(-0.2, 0.4, dot(l, v));
        vec3 diffuse = clamp((vec3(nl_signed) + w) / (1.0 + w), 0.0, 1.0);
        diffuse *= diffuse * (3.0 - 2.0 * diffuse);  // the wrapped ramp eases into the dark side (no flat band)
        color += direct * light_radiance[i] * ((1.0 - fresnel) * c_diff / PI * diffuse
                                               + specular * (nl_signed > 0.0 ? nl : 0.0));
#else
        color += nl * light_radiance[i] * ((1.0 - fresnel) * c_diff / PI + specular);
#endif
    }
    return clamp(pow(color, vec3(1.0 / 2.2)), 0.0, 1.0);
}
"""

VERTEX_SHADER = """
layout(location = 0) in vec3 position;  // world space: every mesh of the face scene sits at identity
layout(location = 1) in vec3 normal;
layout(location = 2) in vec4 color_0;
layout(location = 3) in vec4 material;  // (roughness, specular, scatter, direct light): skin shading
uniform mat4 PV;
#ifdef DEPTH_PUSH
uniform float depth_push;  // move the depth (not the pixel) this far away from the camera
uniform vec3 push_origin;  // the camera position
#endif
#ifdef PER_VERTEX
out vec3 frag_rgb;
#else
out vec3 frag_position;
out vec3 frag_normal;
out vec4 frag_multiplier;
out vec4 frag_material;
#endif

void main()
{
#ifdef DEPTH_PUSH
    vec3 ray = position - push_origin;
    gl_Position = PV * vec4(push_origin + ray * (1.0 + depth_push * inversesqrt(dot(ray, ray))), 1.0);
#else
    gl_Position = PV * vec4(position, 1.0);
#endif
#ifdef PER_VERTEX
    frag_rgb = shade(position, normal, color_0, material);
#else
    frag_position = position;
    frag_normal = normal;
    frag_multiplier = color_0;
    frag_material = material;
#endif
}
"""

FRAGMENT_SHADER = """
out vec4 frag_color;
#ifdef PER_VERTEX
in vec3 frag_rgb;
void main() { frag_color = vec4(frag_rgb, 1.0); }
#else
in vec3 frag_position;
in vec3 frag_normal;
in vec4 frag_multiplier;
in vec4 frag_material;
#ifdef SILHOUETTE
uniform sampler2D silhouette;  // 1 inside the rest skin's outline (openings filled), else 0
#endif
void main()
{
#ifdef SILHOUETTE
    if (texelFetch(silhouette, ivec2(gl_FragCoord.xy), 0).r < 0.5) discard;
#endif
    frag_color = vec4(shade(frag_position, frag_normal, frag_multiplier, frag_material), 1.0);
}
#endif
"""


def shader_sources(lighting: str, n_lights: int, shading: str = "skin",
                   depth_push: bool = False, silhouette: bool = False) -> tuple[str, str]:
    """(vertex, fragment) GLSL 330 sources; the BRDF goes into the stage that lights; `depth_push`
    adds the uniform that draws a mesh further back in depth than it is; `silhouette` (pixel
    lighting) drops the fragments outside a mask texture."""
    if lighting not in LIGHTING:
        raise ValueError(f"lighting must be one of {', '.join(LIGHTING)}, not {lighting!r}")
    if shading not in SHADINGS:
        raise ValueError(f"shading must be one of {', '.join(SHADINGS)}, not {shading!r}")
    head = f"#version 330 core\n#define N_LIGHTS {max(1, int(n_lights))}\n"
    if shading == "skin":
        head += "#define SKIN_SHADING 1\n"
    if depth_push:
        head += "#define DEPTH_PUSH 1\n"
    if silhouette:
        head += "#define SILHOUETTE 1\n"
    if lighting == "vertex":
        head += "#define PER_VERTEX 1\n"
        return head + _SHADE + VERTEX_SHADER, head + FRAGMENT_SHADER
    return head + VERTEX_SHADER, head + _SHADE + FRAGMENT_SHADER


MOUTH_LIGHT_OPEN = 0.12  # lip gap (over the rest gap) x the mouth's width at which the mouth is lit fully


def mouth_light(face, vertices) -> float:
    """0 .. 1: how far the lips are parted (centre gap over its rest value, in mouth widths; a C1
    ramp up to MOUTH_LIGHT_OPEN); 1 for a face without the lip landmarks."""
    names = ("upper_lip_center", "lower_lip_center", "mouth_corner_left", "mouth_corner_right")
    if not all(n in face.landmarks for n in names):
        return 1.0
    up, low, left, right = (face.landmarks[n] for n in names)
    rest = face.vertices
    width = float(np.linalg.norm(rest[left] - rest[right])) or 1.0
    gap = (np.linalg.norm(vertices[up] - vertices[low]) - np.linalg.norm(rest[up] - rest[low])) / width
    t = min(max(gap / MOUTH_LIGHT_OPEN, 0.0), 1.0)
    return float(t * t * (3.0 - 2.0 * t))


def cache_friendly_order(faces: np.ndarray) -> np.ndarray:
    """Triangle order by smallest vertex index (stable): neighbours reuse llvmpipe's vertex cache
    and bin into the same tiles; ~5% off the draw on the default face, the picture unchanged."""
    faces = np.asarray(faces)
    return np.argsort(faces.min(axis=1), kind="stable")


DEFAULT_MATERIAL = (0.60, 0.60, 1.0, 1.0)  # a mesh without per-vertex materials: skin (scene.SKIN_MATERIAL)


class _Mesh:
    """VAO + position/normal VBO (dynamic or static) + colour VBO + material VBO + index buffer."""

    def __init__(self, GL, vertices, normals, colors, faces, dynamic: bool, materials=None):
        self.n_vertices, self.count = len(vertices), int(np.asarray(faces).size)
        self.has_colors = colors is not None
        self.has_materials = materials is not None
        self.vao = GL.glGenVertexArrays(1)
        self.buffers = list(GL.glGenBuffers(2 + self.has_colors + self.has_materials))
        GL.glBindVertexArray(self.vao)
        # positions then normals in one buffer (not interleaved): one glBufferSubData of a
        # contiguous (2N, 3) float32 array per frame
        self.data = np.empty((2 * self.n_vertices, 3), np.float32)
        self.data[:self.n_vertices] = vertices
        self.data[self.n_vertices:] = normals
        GL.glBindBuffer(GL.GL_ARRAY_BUFFER, self.buffers[0])
        GL.glBufferData(GL.GL_ARRAY_BUFFER, self.data.nbytes, self.data,
                        GL.GL_DYNAMIC_DRAW if dynamic else GL.GL_STATIC_DRAW)
        GL.glEnableVertexAttribArray(0)
        GL.glVertexAttribPointer(0, 3, GL.GL_FLOAT, GL.GL_FALSE, 12, ctypes.c_void_p(0))
        GL.glEnableVertexAttribArray(1)
        GL.glVertexAttribPointer(1, 3, GL.GL_FLOAT, GL.GL_FALSE, 12, ctypes.c_void_p(12 * self.n_vertices))
        if self.has_colors:
            rgba = np.ascontiguousarray(colors, dtype=np.float32)
            GL.glBindBuffer(GL.GL_ARRAY_BUFFER, self.buffers[2])
            GL.glBufferData(GL.GL_ARRAY_BUFFER, rgba.nbytes, rgba, GL.GL_STATIC_DRAW)
            GL.glEnableVertexAttribArray(2)
            GL.glVertexAttribPointer(2, 4, GL.GL_FLOAT, GL.GL_FALSE, 16, ctypes.c_void_p(0))
        if self.has_materials:
            values = np.ascontiguousarray(materials, dtype=np.float32).reshape(self.n_vertices, 4)
            GL.glBindBuffer(GL.GL_ARRAY_BUFFER, self.buffers[-1])
            GL.glBufferData(GL.GL_ARRAY_BUFFER, values.nbytes, values, GL.GL_STATIC_DRAW)
            GL.glEnableVertexAttribArray(3)
            GL.glVertexAttribPointer(3, 4, GL.GL_FLOAT, GL.GL_FALSE, 16, ctypes.c_void_p(0))
        indices = np.ascontiguousarray(np.asarray(faces)[cache_friendly_order(faces)], dtype=np.uint32)
        GL.glBindBuffer(GL.GL_ELEMENT_ARRAY_BUFFER, self.buffers[1])
        GL.glBufferData(GL.GL_ELEMENT_ARRAY_BUFFER, indices.nbytes, indices, GL.GL_STATIC_DRAW)
        GL.glBindVertexArray(0)
        GL.glBindBuffer(GL.GL_ARRAY_BUFFER, 0)

    def upload(self, GL, vertices, normals) -> None:
        """Overwrite positions and normals in place with one glBufferSubData."""
        self.data[:self.n_vertices] = vertices
        self.data[self.n_vertices:] = normals
        GL.glBindBuffer(GL.GL_ARRAY_BUFFER, self.buffers[0])
        GL.glBufferSubData(GL.GL_ARRAY_BUFFER, 0, self.data.nbytes, self.data)
        GL.glBindBuffer(GL.GL_ARRAY_BUFFER, 0)

    def draw(self, GL, count: int | None = None) -> None:
        """Draw the bound index buffer's first `count` indices (all of this mesh's by default)."""
        GL.glBindVertexArray(self.vao)
        if not self.has_colors:
            GL.glVertexAttrib4f(2, 1.0, 1.0, 1.0, 1.0)  # current value of a disabled array: context state
        if not self.has_materials:
            GL.glVertexAttrib4f(3, *DEFAULT_MATERIAL)
        GL.glDrawElements(GL.GL_TRIANGLES, self.count if count is None else int(count), GL.GL_UNSIGNED_INT,
                          ctypes.c_void_p(0))

    def delete(self, GL) -> None:
        GL.glDeleteVertexArrays(1, [self.vao])
        GL.glDeleteBuffers(len(self.buffers), self.buffers)


def _primitive_arrays(primitive):
    return primitive.positions, primitive.normals, primitive.color_0, primitive.indices


class FaceDraw:
    """The face scene (skin + static parts) drawn into its own framebuffer.

    `face_scene` is scene.build_scene's FaceScene (pyrender objects, read for geometry, materials,
    lights and camera only, never drawn by pyrender); `samples` > 0 draws into a multisampled
    framebuffer and resolves it (GPU only; software renderers gain nothing from it); `lighting`
    "vertex" or "pixel" and `shading` "skin" or "pbr" (see shader_sources). The static parts are
    drawn once, lit per pixel, into a backdrop that every frame starts from.
    """

    def __init__(self, GL, face_scene, width: int, height: int, samples: int = 0, lighting: str = "vertex",
                 shading: str = "skin"):
        self.GL, self.width, self.height, self.samples = GL, int(width), int(height), int(samples)
        self.lighting, self.shading = lighting, shading
        shader_sources(lighting, 1, shading)  # refuse unknown names before any GL work
        scene = face_scene.scene
        self._meshes, self.programs, self._framebuffers, self._renderbuffers = [], [], [], []
        self._splits = {}  # set_split: slot -> (per-frame part of the skin, its backdrop's (framebuffers, renderbuffers))
        try:
            self._build(GL, face_scene, scene)
        except BaseException:
            self.delete()
            raise

    def _build(self, GL, face_scene, scene) -> None:
        from OpenGL.GL import shaders

        lights = [(-scene.get_pose(node)[:3, 2], node.light.color * node.light.intensity)
                  for node in scene.directional_light_nodes]
        camera = scene.main_camera_node
        projection = camera.camera.get_projection_matrix(width=self.width, height=self.height)
        # y flipped in clip space: GL's first row is then the image's top row, so the frame reads back
        # straight into the caller's array (no flip copy); the flip mirrors the winding (glFrontFace)
        flip = np.diag([1.0, -1.0, 1.0, 1.0])
        pv = (flip @ projection @ np.linalg.inv(scene.get_pose(camera))).astype(np.float32)
        push = float(getattr(face_scene.layout, "parts_depth_push", 0.0))
        self.parts_depth_tested = push > 0
        # parts behind an open mask are kept inside its outline: from the side, the eyeballs and the
        # mouth bag would stand out past the mask's edge
        clip = not self.parts_depth_tested and len(scene.mesh_nodes) > 1
        materials = getattr(face_scene, "materials", {}) or {}
        skin_node = next(node for node in scene.mesh_nodes if node.mesh.name == "skin")
        others = [node for node in scene.mesh_nodes if node is not skin_node]
        for node in [skin_node] + others:  # skin first: self._meshes[0]
            for primitive in node.mesh.primitives:
                positions, normals, colors, faces = _primitive_arrays(primitive)
                dynamic = primitive is face_scene.skin
                mesh = _Mesh(GL, positions, normals, colors, faces, dynamic=dynamic,
                             materials=materials.get(node.mesh.name))
                mesh.cull = not primitive.material.doubleSided
                if dynamic:  # kept for set_split, which cuts the skin into a per-frame and a static mesh
                    self._skin_arrays = (colors, materials.get(node.mesh.name), np.asarray(faces))
                self._meshes.append(mesh)
                # a program per mesh, its uniforms set once: no uniform calls per frame; static
                # meshes are drawn once, so they can afford per-pixel lighting
                vertex_source, fragment_source = shader_sources(
                    self.lighting if dynamic else "pixel", len(lights), self.shading,
                    depth_push=not dynamic and push > 0, silhouette=not dynamic and clip)
                program = shaders.compileProgram(shaders.compileShader(vertex_source, GL.GL_VERTEX_SHADER),
                                                 shaders.compileShader(fragment_source, GL.GL_FRAGMENT_SHADER),
                                                 validate=False)
                self.programs.append(program)
                mesh.program = program
                material = primitive.material
                GL.glUseProgram(program)

                def uniform(name, program=program):
                    return GL.glGetUniformLocation(program, name)

                GL.glUniformMatrix4fv(uniform("PV"), 1, GL.GL_TRUE, pv)
                GL.glUniform3f(uniform("cam_pos"), *scene.get_pose(camera)[:3, 3])
                GL.glUniform3f(uniform("ambient_light"), *scene.ambient_light)
                GL.glUniform4f(uniform("base_color_factor"), *material.baseColorFactor)
                GL.glUniform1f(uniform("metallic_factor"), material.metallicFactor)
                GL.glUniform1f(uniform("roughness_factor"), material.roughnessFactor)
                for i, (direction, radiance) in enumerate(lights):
                    GL.glUniform3f(uniform(f"light_direction[{i}]"), *direction)
                    GL.glUniform3f(uniform(f"light_radiance[{i}]"), *radiance)
                if not lights:
                    GL.glUniform3f(uniform("light_radiance[0]"), 0.0, 0.0, 0.0)
                GL.glUniform1f(uniform("mouth_light"), 1.0)
                if dynamic:
                    self._mouth_light = (program, uniform("mouth_light"))
                if not dynamic and clip:
                    GL.glUniform1i(uniform("silhouette"), 0)
                if not dynamic and push > 0:
                    GL.glUniform1f(uniform("depth_push"), push)
                    GL.glUniform3f(uniform("push_origin"), *scene.get_pose(camera)[:3, 3])
        GL.glUseProgram(0)
        self.skin = self._meshes[0]
        self._draw_fb = self._framebuffer(GL, self.samples, depth=True)
        # multisampled: draw there, resolve into a single-sample buffer for the readback
        self._read_fb = self._framebuffer(GL, 0, depth=False) if self.samples else self._draw_fb
        bg = scene.bg_color
        GL.glClearColor(float(bg[0]), float(bg[1]), float(bg[2]), 1.0)
        GL.glEnable(GL.GL_DEPTH_TEST)
        GL.glDepthFunc(GL.GL_LESS)
        GL.glDisable(GL.GL_BLEND)
        GL.glCullFace(GL.GL_BACK)
        GL.glFrontFace(GL.GL_CW)  # counter-clockwise faces, seen through the y-flipped projection
        GL.glPixelStorei(GL.GL_PACK_ALIGNMENT, 1)  # rows of width * 3 bytes
        self._backdrop_fb = None
        static = self._meshes[1:]
        if static:
            # The static parts (eyes, sockets, mouth bag) never move, so they are drawn once, over
            # the background colour, into a backdrop; a frame starts from a blit of it instead of a
            # clear plus a draw of ~10k triangles (~2 ms at 512 px on llvmpipe). Either they lie
            # behind the skin (the frame clears the depth: the skin wins every depth test), or
            # (parts_depth_tested: a closed head, whose back would hide them) the blit copies their
            # depth too, pushed back by depth_push, and the skin is depth-tested against them.
            texture = self._silhouette_texture(GL, scene, camera, flip, pv) if clip else None
            self._backdrop_fb = self._framebuffer(GL, self.samples, depth=True)
            GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, self._backdrop_fb)
            GL.glViewport(0, 0, self.width, self.height)
            GL.glClear(GL.GL_COLOR_BUFFER_BIT | GL.GL_DEPTH_BUFFER_BIT)
            for mesh in static:
                self._draw_mesh(GL, mesh)
            GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, 0)
            if texture is not None:
                GL.glBindTexture(GL.GL_TEXTURE_2D, 0)
                GL.glDeleteTextures(1, [texture])
            for mesh in static:
                mesh.delete(GL)
                GL.glDeleteProgram(mesh.program)
            self._meshes, self.programs = [self.skin], [self.skin.program]

    def _silhouette_texture(self, GL, scene, camera, flip, pv):
        """Bound R8 texture, 1 inside the rest skin's outline in this view (openings filled, 1 px
        more), 0 outside. The outline is drawn once through a field of view WIDENED times wider
        than the camera's (so the whole head is in it even zoomed in, and an opening never touches
        the border), up to 4 times finer, then sampled at the camera's pixels."""
        from scipy.ndimage import binary_dilation, binary_fill_holes

        lens = camera.camera
        narrow = float(lens.yfov)
        wide = float(2.0 * np.arctan(np.tan(Y_FOV_OUTLINE / 2) * WIDENED))
        lens.yfov = wide
        try:
            projection = lens.get_projection_matrix(width=self.width, height=self.height)
        finally:
            lens.yfov = narrow
        wide_pv = (flip @ projection @ np.linalg.inv(scene.get_pose(camera))).astype(np.float32)
        scale = np.tan(narrow / 2) / np.tan(wide / 2)  # camera pixel -> outline pixel, about the centre
        # the outline drawn this many times finer (at most 2048 px a side)
        fine = int(np.clip(np.ceil(1.0 / scale), 1, max(1, min(4, 2048 // max(self.width, self.height)))))
        height, width = self.height * fine, self.width * fine
        scratch = GL.glGenFramebuffers(1)
        buffers = GL.glGenRenderbuffers(2)
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, scratch)
        for buffer, (fmt, point) in zip(buffers, [(GL.GL_RGBA8, GL.GL_COLOR_ATTACHMENT0),
                                                  (GL.GL_DEPTH_COMPONENT24, GL.GL_DEPTH_ATTACHMENT)]):
            GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, buffer)
            GL.glRenderbufferStorage(GL.GL_RENDERBUFFER, fmt, width, height)
            GL.glFramebufferRenderbuffer(GL.GL_FRAMEBUFFER, point, GL.GL_RENDERBUFFER, buffer)
        GL.glViewport(0, 0, width, height)
        GL.glClearColor(0.0, 0.0, 0.0, 0.0)
        GL.glClear(GL.GL_COLOR_BUFFER_BIT | GL.GL_DEPTH_BUFFER_BIT)
        location = GL.glGetUniformLocation(self.skin.program, "PV")
        GL.glUseProgram(self.skin.program)
        GL.glUniformMatrix4fv(location, 1, GL.GL_TRUE, wide_pv)
        self._draw_mesh(GL, self.skin)
        GL.glUseProgram(self.skin.program)
        GL.glUniformMatrix4fv(location, 1, GL.GL_TRUE, pv)
        GL.glUseProgram(0)
        alpha = np.empty((height, width, 4), np.uint8)
        GL.glReadPixels(0, 0, width, height, GL.GL_RGBA, GL.GL_UNSIGNED_BYTE, alpha)
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, 0)
        GL.glDeleteFramebuffers(1, [scratch])
        GL.glDeleteRenderbuffers(2, buffers)
        outline = binary_fill_holes(alpha[:, :, 3] > 0)
        rows = np.floor(((np.arange(self.height) + 0.5 - self.height / 2) * scale + self.height / 2) * fine).astype(int)
        cols = np.floor(((np.arange(self.width) + 0.5 - self.width / 2) * scale + self.width / 2) * fine).astype(int)
        inside_r, inside_c = (rows >= 0) & (rows < height), (cols >= 0) & (cols < width)
        mask = np.zeros((self.height, self.width), bool)
        mask[np.ix_(inside_r, inside_c)] = outline[np.ix_(rows[inside_r], cols[inside_c])]
        mask = np.ascontiguousarray(binary_dilation(mask, iterations=1), dtype=np.uint8) * 255
        texture = GL.glGenTextures(1)
        GL.glActiveTexture(GL.GL_TEXTURE0)
        GL.glBindTexture(GL.GL_TEXTURE_2D, texture)
        GL.glPixelStorei(GL.GL_UNPACK_ALIGNMENT, 1)
        GL.glTexImage2D(GL.GL_TEXTURE_2D, 0, GL.GL_R8, self.width, self.height, 0, GL.GL_RED,
                        GL.GL_UNSIGNED_BYTE, mask)
        GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_MIN_FILTER, GL.GL_NEAREST)
        GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_MAG_FILTER, GL.GL_NEAREST)
        background = scene.bg_color
        GL.glClearColor(float(background[0]), float(background[1]), float(background[2]), 1.0)
        return texture

    def _framebuffer(self, GL, samples: int, depth: bool, framebuffers=None, renderbuffers=None):
        """A new framebuffer with an RGBA8 (and a 24-bit depth) renderbuffer, width x height; its
        names go into the given lists (default: this FaceDraw's, freed by delete)."""
        framebuffers = self._framebuffers if framebuffers is None else framebuffers
        renderbuffers = self._renderbuffers if renderbuffers is None else renderbuffers
        framebuffer = GL.glGenFramebuffers(1)
        framebuffers.append(framebuffer)
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, framebuffer)
        attachments = [(GL.GL_RGBA8, GL.GL_COLOR_ATTACHMENT0)]
        if depth:
            attachments.append((GL.GL_DEPTH_COMPONENT24, GL.GL_DEPTH_ATTACHMENT))
        for fmt, point in attachments:
            renderbuffer = GL.glGenRenderbuffers(1)
            renderbuffers.append(renderbuffer)
            GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, renderbuffer)
            if samples:
                GL.glRenderbufferStorageMultisample(GL.GL_RENDERBUFFER, samples, fmt, self.width, self.height)
            else:
                GL.glRenderbufferStorage(GL.GL_RENDERBUFFER, fmt, self.width, self.height)
            GL.glFramebufferRenderbuffer(GL.GL_FRAMEBUFFER, point, GL.GL_RENDERBUFFER, renderbuffer)
        status = GL.glCheckFramebufferStatus(GL.GL_FRAMEBUFFER)
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, 0)
        if status != GL.GL_FRAMEBUFFER_COMPLETE:
            raise RuntimeError(f"offscreen framebuffer incomplete (status 0x{int(status):x})")
        return framebuffer

    @staticmethod
    def _draw_mesh(GL, mesh) -> None:
        (GL.glEnable if mesh.cull else GL.glDisable)(GL.GL_CULL_FACE)
        GL.glUseProgram(mesh.program)
        mesh.draw(GL)
        GL.glBindVertexArray(0)
        GL.glUseProgram(0)

    def upload_skin(self, vertices, normals) -> None:
        self.skin.upload(self.GL, vertices, normals)

    def set_split(self, split, rest_vertices=None, rest_normals=None, slot: str = "wide") -> None:
        """Cut the skin (split.SkinSplit, None = forget the slot's cut): its static triangles are drawn
        once, in the pose `rest_vertices` with `rest_normals`, into the slot's backdrop, colour and
        depth, over the static parts; `draw(split=slot)` then draws only the per-frame mesh
        (`upload_split`) over that backdrop, so occlusion between the two stays as in a whole draw.
        Several slots (cuts of different poses) can be kept at once."""
        GL = self.GL
        self._delete_split(slot)
        if split is None:
            return
        colors, materials, _ = self._skin_arrays
        pick = (lambda values: None if values is None else np.asarray(values)[split.drawn])
        framebuffers, renderbuffers = [], []
        mesh = _Mesh(GL, rest_vertices[split.drawn], rest_normals[split.drawn], pick(colors),
                     split.drawn_faces, dynamic=True, materials=pick(materials))
        mesh.cull, mesh.program = self.skin.cull, self.skin.program
        self._splits[slot] = (mesh, (framebuffers, renderbuffers))
        backdrop = self._framebuffer(GL, self.samples, depth=True, framebuffers=framebuffers,
                                     renderbuffers=renderbuffers)
        self._start_frame(GL, backdrop)  # the static parts, exactly as a whole frame starts
        if len(split.static_faces):
            static = _Mesh(GL, rest_vertices, rest_normals, colors, split.static_faces, dynamic=False,
                           materials=materials)
            static.cull, static.program = self.skin.cull, self.skin.program
            try:
                self._draw_mesh(GL, static)
            finally:
                static.delete(GL)
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, 0)

    def derive_split(self, slot: str, split, vertices, from_slot: str, kept_faces) -> None:
        """Cut the skin for `split` (a subset of `from_slot`'s cut) over a backdrop made from
        `from_slot`'s: its backdrop plus `kept_faces` of its per-frame mesh (indices into that mesh)
        as last uploaded, i.e. the frame just drawn with it; `vertices` seed the new per-frame mesh."""
        GL = self.GL
        self._delete_split(slot)
        source, (source_fbs, _) = self._splits[from_slot]
        colors, materials, _ = self._skin_arrays
        pick = (lambda values: None if values is None else np.asarray(values)[split.drawn])
        framebuffers, renderbuffers = [], []
        drawn = np.asarray(vertices)[split.drawn]
        mesh = _Mesh(GL, drawn, np.zeros_like(drawn), pick(colors), split.drawn_faces, dynamic=True,
                     materials=pick(materials))
        mesh.cull, mesh.program = self.skin.cull, self.skin.program
        self._splits[slot] = (mesh, (framebuffers, renderbuffers))
        backdrop = self._framebuffer(GL, self.samples, depth=True, framebuffers=framebuffers,
                                     renderbuffers=renderbuffers)
        GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, source_fbs[0])
        GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, backdrop)
        GL.glBlitFramebuffer(0, 0, self.width, self.height, 0, 0, self.width, self.height,
                             GL.GL_COLOR_BUFFER_BIT | GL.GL_DEPTH_BUFFER_BIT, GL.GL_NEAREST)
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, backdrop)
        GL.glViewport(0, 0, self.width, self.height)
        if len(kept_faces):
            indices = np.ascontiguousarray(np.asarray(kept_faces)[cache_friendly_order(kept_faces)], dtype=np.uint32)
            element = GL.glGenBuffers(1)
            (GL.glEnable if source.cull else GL.glDisable)(GL.GL_CULL_FACE)
            GL.glUseProgram(source.program)
            GL.glBindVertexArray(source.vao)
            try:
                GL.glBindBuffer(GL.GL_ELEMENT_ARRAY_BUFFER, element)
                GL.glBufferData(GL.GL_ELEMENT_ARRAY_BUFFER, indices.nbytes, indices, GL.GL_STREAM_DRAW)
                source.draw(GL, count=indices.size)
            finally:
                GL.glBindBuffer(GL.GL_ELEMENT_ARRAY_BUFFER, source.buffers[1])  # the VAO's own again
                GL.glBindVertexArray(0)
                GL.glUseProgram(0)
                GL.glDeleteBuffers(1, [element])
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, 0)

    def upload_split(self, vertices, normals, slot: str = "wide") -> None:
        """Positions and normals of the slot's per-frame mesh's vertices (split.drawn order)."""
        self._splits[slot][0].upload(self.GL, vertices, normals)

    def _delete_split(self, slot: str | None = None) -> None:
        """Free one slot's cut (None: every slot's)."""
        GL = self.GL
        for name in list(self._splits) if slot is None else [slot]:
            if name not in self._splits:
                continue
            mesh, (framebuffers, renderbuffers) = self._splits.pop(name)
            mesh.delete(GL)
            GL.glDeleteFramebuffers(len(framebuffers), framebuffers)
            GL.glDeleteRenderbuffers(len(renderbuffers), renderbuffers)

    def _start_frame(self, GL, framebuffer) -> None:
        """Bind `framebuffer` holding the static parts' backdrop (or the clear colour) with the depth
        the skin is tested against: theirs if they are depth-tested, else cleared."""
        if self._backdrop_fb is not None:
            GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, self._backdrop_fb)
            GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, framebuffer)
            mask = GL.GL_COLOR_BUFFER_BIT | (GL.GL_DEPTH_BUFFER_BIT if self.parts_depth_tested else 0)
            GL.glBlitFramebuffer(0, 0, self.width, self.height, 0, 0, self.width, self.height,
                                 mask, GL.GL_NEAREST)
            GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, framebuffer)
            GL.glViewport(0, 0, self.width, self.height)
            if not self.parts_depth_tested:
                GL.glClear(GL.GL_DEPTH_BUFFER_BIT)
        else:
            GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, framebuffer)
            GL.glViewport(0, 0, self.width, self.height)
            GL.glClear(GL.GL_COLOR_BUFFER_BIT | GL.GL_DEPTH_BUFFER_BIT)

    def set_mouth_light(self, value: float) -> None:
        """How much light reaches the teeth and tongue (0 lips closed .. 1 open), for the next draws."""
        program, location = self._mouth_light
        self.GL.glUseProgram(program)
        self.GL.glUniform1f(location, float(value))
        self.GL.glUseProgram(0)

    def draw(self, split: str | bool = False) -> np.ndarray:
        """Draw every mesh and read the frame back: a new RGB uint8 (height, width, 3) array;
        `split`: a slot of set_split (True: "wide"): only its per-frame mesh over its backdrop
        (False: the whole skin).

        GL_RGB straight into the new array: on llvmpipe 0.4 ms at 512 px against 1.9 ms for
        GL_RGBA into a preallocated buffer plus numpy's flip-and-drop-alpha copy (1.5 vs 7.9 at 1024).
        """
        GL = self.GL
        if split:
            mesh, (framebuffers, _) = self._splits["wide" if split is True else split]
            GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, framebuffers[0])
            GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, self._draw_fb)
            GL.glBlitFramebuffer(0, 0, self.width, self.height, 0, 0, self.width, self.height,
                                 GL.GL_COLOR_BUFFER_BIT | GL.GL_DEPTH_BUFFER_BIT, GL.GL_NEAREST)
            GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, self._draw_fb)
            GL.glViewport(0, 0, self.width, self.height)
            self._draw_mesh(GL, mesh)
        else:
            self._start_frame(GL, self._draw_fb)
            self._draw_mesh(GL, self.skin)
        if self._draw_fb != self._read_fb:
            GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, self._draw_fb)
            GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, self._read_fb)
            GL.glBlitFramebuffer(0, 0, self.width, self.height, 0, 0, self.width, self.height,
                                 GL.GL_COLOR_BUFFER_BIT, GL.GL_NEAREST)
        GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, self._read_fb)
        image = np.empty((self.height, self.width, 3), np.uint8)
        GL.glReadPixels(0, 0, self.width, self.height, GL.GL_RGB, GL.GL_UNSIGNED_BYTE, image)
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, 0)
        return image

    def delete(self) -> None:
        """Free every GL object (context current); safe to call twice."""
        GL = self.GL
        self._delete_split()
        for mesh in self._meshes:
            mesh.delete(GL)
        for program in self.programs:
            GL.glDeleteProgram(program)
        if self._framebuffers:
            GL.glDeleteFramebuffers(len(self._framebuffers), self._framebuffers)
        if self._renderbuffers:
            GL.glDeleteRenderbuffers(len(self._renderbuffers), self._renderbuffers)
        self._meshes, self.programs, self._framebuffers, self._renderbuffers = [], [], [], []
