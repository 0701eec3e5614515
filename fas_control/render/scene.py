"""The face scene: skin material, key/fill/rim lights, a framing camera, eyeballs and a mouth bag.

Geometry and poses are pure numpy functions; `build_scene` turns them into a pyrender.Scene and
must run after `gl.choose_platform()` (it imports pyrender).  The eyeballs and the mouth bag are
static meshes behind the openings, placed from the face's rest landmarks; the renderer draws them
in the back half of the depth range, so they show only through openings, never through skin.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh

BACKGROUND = (0.30, 0.31, 0.33)
SKIN_COLOR = (0.66, 0.40, 0.30)
SKIN_ROUGHNESS = 0.62
SCLERA_COLOR = (0.92, 0.90, 0.86)
IRIS_COLOR = (0.28, 0.18, 0.10)
PUPIL_COLOR = (0.02, 0.02, 0.02)
MOUTH_COLOR = (0.16, 0.045, 0.05)
LIP_COLOR = (0.55, 0.25, 0.22)
LIP_SMOOTHING = 2  # rounds of neighbour averaging that soften the edge of the lip tint
SOCKET_COLOR = (0.30, 0.13, 0.12)
AMBIENT = (0.10, 0.095, 0.095)
Y_FOV = np.radians(24.0)
EYEBALL_RADIUS, IRIS_RADIUS, PUPIL_RADIUS = 0.66, 0.21, 0.085  # times the eye opening's width
FRAME_MARGIN = 1.12

# (direction the light travels, colour, intensity): key from the viewer's upper left,
# fill from the right, rim from behind and above.
LIGHTS = (
    ((0.65, -0.55, -0.9), (1.00, 0.95, 0.88), 3.4),
    ((-0.9, 0.1, -0.7), (0.85, 0.92, 1.00), 0.9),
    ((0.0, -0.6, 1.0), (1.00, 1.00, 1.00), 2.2),
)


@dataclass
class StaticPart:
    """A static, vertex-coloured mesh of the scene (an eyeball, a socket, the mouth bag)."""

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    colors: np.ndarray  # (N, 3) linear RGB per vertex
    roughness: float = 0.5


@dataclass
class FaceLayout:
    """Where the camera, the lights and the static parts go for one face (all in face units)."""

    camera_pose: np.ndarray
    y_fov: float
    z_near: float
    z_far: float
    light_poses: list[np.ndarray]
    parts: list[StaticPart] = field(default_factory=list)


def look_along(direction, position=(0.0, 0.0, 0.0)) -> np.ndarray:
    """4x4 pose whose -z axis points along `direction` (pyrender cameras and lights look down -z)."""
    forward = np.asarray(direction, dtype=np.float64)
    forward = forward / np.linalg.norm(forward)
    up = np.array([0.0, 1.0, 0.0]) if abs(forward[1]) < 0.95 else np.array([0.0, 0.0, 1.0])
    right = np.cross(forward, up)
    right /= np.linalg.norm(right)
    true_up = np.cross(right, forward)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = right, true_up, -forward, position
    return pose


def frame_camera(vertices: np.ndarray, aspect: float, y_fov: float = Y_FOV,
                 margin: float = FRAME_MARGIN) -> tuple[np.ndarray, float, float]:
    """Front camera pose (on +z, looking at -z) framing the bounds; returns (pose, z_near, z_far)."""
    low, high = vertices.min(axis=0), vertices.max(axis=0)
    center, half = (low + high) / 2, (high - low) / 2 * margin
    tan_half = np.tan(y_fov / 2)
    distance = max(half[1] / tan_half, half[0] / (tan_half * aspect)) + half[2]
    pose = np.eye(4)
    pose[:3, 3] = center + np.array([0.0, 0.0, distance])
    depth = high[2] - low[2]
    z_near = max(1e-4 * distance, distance - half[2] - 2.0 * depth) * 0.5
    z_far = distance + 3.0 * max(depth, half[0], half[1])
    return pose, float(z_near), float(z_far)


def _has(face, *names) -> bool:
    return all(name in face.landmarks for name in names)


def _point(face, name) -> np.ndarray:
    return face.vertices[face.landmarks[name]]


def eyeball(center, radius, iris_angle=np.radians(30), pupil_angle=np.radians(12), sections=64):
    """Sphere looking along +z: white sclera, dark iris, black pupil with round, crisp edges.

    A surface of revolution about z with a pair of close rings at each colour edge, so the
    iris and pupil are circles (an icosphere's vertex colours give hexagons).
    """
    edge = np.radians(0.4)
    latitudes = np.unique(np.concatenate([
        np.linspace(0.0, np.pi, 25), [pupil_angle - edge, pupil_angle + edge, iris_angle - edge, iris_angle + edge],
        np.linspace(0.0, iris_angle + edge, 8)]))
    latitudes = latitudes[::-1]  # from the back pole to the front one: faces wind outward
    sphere = trimesh.creation.revolve(np.column_stack([np.sin(latitudes), np.cos(latitudes)]), sections=sections)
    unit = np.asarray(sphere.vertices)
    angle = np.arccos(np.clip(unit[:, 2], -1.0, 1.0))
    colors = np.where((angle < pupil_angle)[:, None], PUPIL_COLOR,
                      np.where((angle < iris_angle)[:, None], IRIS_COLOR, SCLERA_COLOR))
    return unit * radius + center, np.asarray(sphere.faces), colors


def bowl(center, radii, subdivisions=3):
    """Back half of an ellipsoid, open toward +z and wound to face its inside."""
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    unit, faces = np.asarray(sphere.vertices), np.asarray(sphere.faces)
    keep = (unit[faces][:, :, 2] <= 1e-9).all(axis=1)
    used, remap = np.unique(faces[keep], return_inverse=True)
    inside_faces = remap.reshape(-1, 3)[:, ::-1]
    return unit[used] * np.asarray(radii) + center, inside_faces


def eye_parts(face, side: str) -> list[StaticPart]:
    """Eyeball and dark socket behind one eye opening, sized from its corners and lids."""
    names = [f"eye_inner_corner_{side}", f"eye_outer_corner_{side}", f"upper_lid_{side}", f"lower_lid_{side}"]
    if not _has(face, *names):
        return []
    inner, outer, upper, lower = (_point(face, n) for n in names)
    width = np.linalg.norm(outer - inner)
    center = np.mean([inner, outer, upper, lower], axis=0)
    radius = EYEBALL_RADIUS * width  # generous, so a wide-open lid never shows the socket
    front_z = max(upper[2], lower[2])
    eye_center = np.array([center[0], center[1], front_z - 1.02 * radius])
    vertices, faces, colors = eyeball(eye_center, radius, iris_angle=np.arcsin(IRIS_RADIUS * width / radius),
                                      pupil_angle=np.arcsin(PUPIL_RADIUS * width / radius))
    socket_center = np.array([center[0], center[1], min(inner[2], outer[2]) - 0.05 * width])
    socket_v, socket_f = bowl(socket_center, (0.75 * width, 1.0 * width, 1.1 * radius))
    return [StaticPart(f"eyeball_{side}", vertices, faces, colors, roughness=0.25),
            StaticPart(f"socket_{side}", socket_v, socket_f,
                       np.tile(SOCKET_COLOR, (len(socket_v), 1)), roughness=0.9)]


def mouth_part(face) -> list[StaticPart]:
    """Dark bag behind the lips, deep and tall enough for an open jaw."""
    names = ["mouth_corner_left", "mouth_corner_right", "upper_lip_center", "lower_lip_center"]
    if not _has(face, *names):
        return []
    left, right, upper, lower = (_point(face, n) for n in names)
    width = np.linalg.norm(left - right)
    center_x = (left[0] + right[0]) / 2
    center_y = (upper[1] + lower[1]) / 2 - 0.15 * width
    rim_z = min(left[2], right[2]) - 0.12 * width
    vertices, faces = bowl(np.array([center_x, center_y, rim_z]), (0.8 * width, 0.9 * width, 0.7 * width))
    return [StaticPart("mouth_bag", vertices, faces, np.tile(MOUTH_COLOR, (len(vertices), 1)), roughness=0.95)]


def layout_face(face, width: int, height: int) -> FaceLayout:
    """Camera, lights and static parts for `face` at rest, for a width x height image."""
    camera_pose, z_near, z_far = frame_camera(face.vertices, width / height)
    target = camera_pose[:3, 3] - np.array([0.0, 0.0, 1.0])
    light_poses = [look_along(direction, target) for direction, _, _ in LIGHTS]
    parts = eye_parts(face, "left") + eye_parts(face, "right") + mouth_part(face)
    return FaceLayout(camera_pose, Y_FOV, z_near, z_far, light_poses, parts)


@dataclass
class FaceScene:
    """A pyrender scene for one face and the primitive whose vertices change every frame."""

    scene: object
    skin: object
    layout: FaceLayout


def skin_colors(face) -> np.ndarray | None:
    """Per-vertex RGBA multipliers of the skin colour (lips tinted from face.parts["lips"]), or None."""
    lips = getattr(face, "parts", {}).get("lips")
    if lips is None or len(lips) == 0:
        return None
    from .normals import face_incidence

    incidence = face_incidence(face.faces, len(face.vertices))
    degree = np.maximum(np.asarray(incidence.sum(axis=1)).ravel(), 1)
    weight = np.zeros(len(face.vertices))
    weight[np.unique(face.faces[np.asarray(lips)])] = 1.0
    for _ in range(LIP_SMOOTHING):
        weight = (incidence @ (incidence.T @ weight / 3.0)) / degree
    tint = np.asarray(LIP_COLOR) / np.asarray(SKIN_COLOR)
    rgb = 1.0 + weight[:, None] * (tint - 1.0)
    return np.hstack([rgb, np.ones((len(rgb), 1))])


def skin_material():
    """Warm, fairly rough, non-metallic skin (double-sided so lip insides never show the background)."""
    import pyrender

    return pyrender.MetallicRoughnessMaterial(
        baseColorFactor=(*SKIN_COLOR, 1.0), metallicFactor=0.0, roughnessFactor=SKIN_ROUGHNESS,
        doubleSided=True, name="skin")


def merge_parts(parts: list[StaticPart]) -> StaticPart:
    """All static parts as one mesh, so they cost a single draw call."""
    offsets = np.cumsum([0] + [len(p.vertices) for p in parts])[:-1]
    return StaticPart("static_parts", np.vstack([p.vertices for p in parts]),
                      np.vstack([p.faces + o for p, o in zip(parts, offsets)]),
                      np.vstack([p.colors for p in parts]),
                      roughness=float(np.mean([p.roughness for p in parts])))


def _part_primitive(part: StaticPart):
    import pyrender

    from .normals import VertexNormals

    normals = VertexNormals(part.faces, len(part.vertices))(part.vertices)
    material = pyrender.MetallicRoughnessMaterial(
        baseColorFactor=(1.0, 1.0, 1.0, 1.0), metallicFactor=0.0, roughnessFactor=part.roughness,
        name=part.name)
    colors = np.hstack([part.colors, np.ones((len(part.colors), 1))])
    return pyrender.Primitive(positions=part.vertices, normals=normals, indices=part.faces,
                              color_0=colors, material=material, mode=4)


def build_scene(face, width: int, height: int, vertices=None, normals=None, parts: bool = True) -> FaceScene:
    """pyrender.Scene with the skin (from `vertices`, default the rest pose), lights, camera and,
    if `parts`, the eyeballs and the mouth bag."""
    import pyrender

    from .normals import VertexNormals

    vertices = face.vertices if vertices is None else np.asarray(vertices)
    if normals is None:
        normals = VertexNormals(face.faces, len(face.vertices))(vertices)
    layout = layout_face(face, width, height)
    scene = pyrender.Scene(bg_color=(*BACKGROUND, 1.0), ambient_light=AMBIENT, name=face.name)
    skin = pyrender.Primitive(positions=vertices, normals=normals, indices=face.faces,
                              color_0=skin_colors(face), material=skin_material(), mode=4)
    scene.add(pyrender.Mesh([skin], name="skin"))
    if parts and layout.parts:
        scene.add(pyrender.Mesh([_part_primitive(merge_parts(layout.parts))], name="static_parts"))
    for pose, (_, color, intensity) in zip(layout.light_poses, LIGHTS):
        scene.add(pyrender.DirectionalLight(color=color, intensity=intensity), pose=pose)
    camera = pyrender.PerspectiveCamera(yfov=layout.y_fov, aspectRatio=width / height,
                                        znear=layout.z_near, zfar=layout.z_far)
    scene.add(camera, pose=layout.camera_pose)
    return FaceScene(scene, skin, layout)
