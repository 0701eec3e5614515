"""The face scene: skin and part materials, key/fill/rim lights, a camera framing the head, eyeballs.

Geometry and poses are pure numpy functions; `build_scene` turns them into a pyrender.Scene and
must run after `gl.choose_platform()` (it imports pyrender).  The eyeballs (and, for faces without
a mouth cavity, a dark mouth bag) are static meshes behind the openings. For a face that places
its own eyeballs (`Face.eyeballs`, a closed head) the renderer depth-tests them against the skin,
pushed back by one eyeball radius so a lid dipping into the eyeball still wins; for the older
masks (nothing behind the openings) it draws them in the back half of the depth range, so they
show only through openings, never through skin.

The skin mesh carries per-vertex colours and materials from `Face.parts` (lips, brows, lashes,
hair, teeth, tongue, mouth cavity; see PART_MATERIALS), soft-edged where a part meets the skin.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh

BACKGROUND = (0.30, 0.31, 0.33)
SKIN_COLOR = (0.58, 0.32, 0.22)
SKIN_ROUGHNESS = 0.62
SCLERA_COLOR = (0.80, 0.77, 0.72)
CARUNCLE_COLOR = (0.50, 0.20, 0.18)  # the pink of the inner corner (linear)
SCLERA_CORNER = (0.82, 0.70, 0.68)  # the white's multiplier at the eye's corners: dimmer and warmer
IRIS_COLOR = (0.28, 0.18, 0.10)
PUPIL_COLOR = (0.02, 0.02, 0.02)
MOUTH_COLOR = (0.16, 0.045, 0.05)
LIP_COLOR = (0.40, 0.10, 0.10)
LIP_SMOOTHING = 2  # rounds of neighbour averaging that soften the edge of the lip tint
SOCKET_COLOR = (0.30, 0.13, 0.12)
AMBIENT = (0.07, 0.065, 0.065)
Y_FOV = np.radians(24.0)
EYEBALL_RADIUS, IRIS_RADIUS, PUPIL_RADIUS = 0.66, 0.21, 0.085  # times the eye opening's width
GIVEN_IRIS_RADIUS, GIVEN_PUPIL_RADIUS = 0.20, 0.08  # times the corner-to-corner width, for Face.eyeballs
IRIS_RIM_COLOR = (0.10, 0.065, 0.04)  # the darker limbal ring at the iris's edge
LID_SHADOW = 0.45  # how much the upper lid darkens the top of the eyeball
CORNEA_RATIO = 0.6  # cornea radius / eyeball radius (about 7.8 / 12 mm in people)
FRAME_MARGIN = 1.12
# The head, for framing: what lies above HEAD_BELOW_CHIN x the chin-to-eye-line height below the chin
# (room for an open jaw); the neck and shoulders below it stay out of the picture.
HEAD_BELOW_CHIN = 0.30

# Materials: (roughness, specular (x 0.04 = F0), scatter (wrap / subsurface amount), direct light
# (1 = lit like open skin, less for parts inside the mouth that the lips and cheeks shade; negative:
# -value x the mouth's opening (fast.mouth_light), for the teeth and tongue, which closed lips
# leave in the dark though the slit between them lets the eye in)).
SKIN_MATERIAL = (0.60, 0.60, 1.0, 1.0)
# part-name prefix -> (linear RGB, material)
PART_MATERIALS = {
    "lips": (LIP_COLOR, (0.30, 1.10, 1.0, 1.0)),
    "brow": ((0.060, 0.040, 0.028), (0.80, 0.35, 0.15, 1.0)),
    "lash": ((0.030, 0.022, 0.018), (0.70, 0.30, 0.0, 1.0)),
    "hair": ((0.070, 0.048, 0.034), (0.70, 0.35, 0.10, 1.0)),
    "teeth": ((0.84, 0.78, 0.65), (0.32, 0.80, 0.35, -0.85)),  # < 0: lit only as far as the lips part
    "tongue": ((0.55, 0.17, 0.17), (0.55, 0.60, 1.0, -0.50)),
    "mouth_inner": ((0.24, 0.055, 0.055), (0.45, 0.70, 0.6, 0.30)),
    "nostril": ((0.10, 0.035, 0.03), (0.70, 0.40, 0.6, 0.35)),
}
SOFT_EDGED = ("lips", "brow", "hair", "nostril")
HAIR_STREAKS = 0.22  # brightness swing of the hair's streaks
SKIN_MOTTLE = (0.045, 0.065, 0.065)  # RGB swing of the skin's blotches (redder where green and blue dip)
# Skin tone zones: (landmarks, radius in eye widths, RGB multiplier at the centre)
SKIN_ZONES = (
    (("cheek_left", "cheek_right"), 0.9, (1.04, 0.91, 0.89)),  # flushed cheeks
    (("nose_tip",), 0.5, (1.02, 0.94, 0.93)),
    (("chin",), 0.9, (0.93, 0.94, 0.975)),  # a faint beard shadow: chin, upper lip, round the mouth
    (("upper_lip_center",), 0.45, (0.95, 0.95, 0.98)),
    (("mouth_corner_left", "mouth_corner_right"), 0.6, (0.95, 0.95, 0.98)),
    (("lower_lid_left", "lower_lid_right"), 0.35, (0.95, 0.92, 0.94)),  # the thin skin under the eyes
)  # parts whose edge on the skin is blended, not cut
EYEBALL_MATERIAL = (0.12, 1.20, 0.25, 1.0)  # wet: a small, sharp highlight (static: lit per pixel)
DARK_MATERIAL = (0.9, 0.3, 0.0, 0.6)  # socket and mouth bag

# (direction the light travels, colour, intensity): key from the viewer's upper left,
# fill from the right, rim from behind and above.
LIGHTS = (
    ((0.65, -0.55, -0.9), (1.00, 0.95, 0.88), 3.6),
    ((-0.9, 0.1, -0.7), (0.85, 0.92, 1.00), 0.6),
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
    material: tuple = DARK_MATERIAL  # (roughness, specular, scatter, direct light) for the skin shading


@dataclass
class FaceLayout:
    """Where the camera, the lights and the static parts go for one face (all in face units)."""

    camera_pose: np.ndarray
    y_fov: float
    z_near: float
    z_far: float
    light_poses: list[np.ndarray]
    parts: list[StaticPart] = field(default_factory=list)
    parts_depth_push: float = 0.0  # > 0: parts depth-tested, pushed back this far; 0: always behind skin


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
                 margin: float = FRAME_MARGIN, yaw: float = 0.0) -> tuple[np.ndarray, float, float]:
    """Camera pose framing the points' bounds as seen from `yaw` radians about +y (0: on +z,
    looking at -z; see view.yaw_rotation); returns (pose, z_near, z_far)."""
    from .view import yaw_rotation

    rotation = yaw_rotation(yaw)
    seen = np.asarray(vertices) @ rotation  # the points in the camera's axes
    low, high = seen.min(axis=0), seen.max(axis=0)
    center, half = (low + high) / 2, (high - low) / 2 * margin
    tan_half = np.tan(y_fov / 2)
    distance = max(half[1] / tan_half, half[0] / (tan_half * aspect)) + half[2]
    pose = np.eye(4)
    pose[:3, :3] = rotation
    pose[:3, 3] = rotation @ (center + np.array([0.0, 0.0, distance]))
    depth = high[2] - low[2]
    z_near = max(1e-4 * distance, distance - half[2] - 2.0 * depth) * 0.5
    z_far = distance + 3.0 * max(depth, half[0], half[1])
    return pose, float(z_near), float(z_far)


def head_points(face) -> np.ndarray:
    """The rest vertices of the head (everything above a little below the chin: room for an open
    jaw), for framing; every vertex where the face lacks the chin and eye landmarks."""
    vertices = face.vertices
    if not _has(face, "chin", "eye_center_left", "eye_center_right"):
        return vertices
    eye_y = (_point(face, "eye_center_left")[1] + _point(face, "eye_center_right")[1]) / 2
    chin_y = _point(face, "chin")[1]
    height = eye_y - chin_y
    if not height > 0:
        return vertices
    inside = vertices[:, 1] >= chin_y - HEAD_BELOW_CHIN * height  # the neck and below stay out
    return vertices[inside] if inside.sum() >= 3 else vertices


def _has(face, *names) -> bool:
    return all(name in face.landmarks for name in names)


def _point(face, name) -> np.ndarray:
    return face.vertices[face.landmarks[name]]


def _cornea(unit: np.ndarray, limbus: float, ratio: float) -> np.ndarray:
    """Unit-sphere points with the cap inside `limbus` radians of +z moved onto a smaller sphere
    (radius `ratio`) through the limbus circle: the cornea's bulge, which pulls the lights'
    highlights onto the iris."""
    angle = np.arccos(np.clip(unit[:, 2], -1.0, 1.0))
    ring = np.sin(limbus)
    if ratio <= ring:
        return unit
    center_z = np.cos(limbus) - np.sqrt(ratio ** 2 - ring ** 2)
    cap_angle = np.arcsin(ring / ratio)
    inside = angle < limbus
    phi = angle[inside] / limbus * cap_angle
    azimuth = np.arctan2(unit[inside, 1], unit[inside, 0])
    out = unit.copy()
    out[inside] = np.column_stack([ratio * np.sin(phi) * np.cos(azimuth), ratio * np.sin(phi) * np.sin(azimuth),
                                   center_z + ratio * np.cos(phi)])
    return out


def eyeball(center, radius, iris_angle=np.radians(30), pupil_angle=np.radians(12), sections=64,
            cornea: float | None = CORNEA_RATIO):
    """Sphere looking along +z: white sclera, dark iris, black pupil with round, crisp edges.

    A surface of revolution about z with a pair of close rings at each colour edge, so the
    iris and pupil are circles (an icosphere's vertex colours give hexagons). The iris darkens
    toward its rim, the top of the ball lies in the upper lid's shadow, and the cornea (radius
    `cornea` x the ball's, None for none) bulges over the iris.
    """
    edge = np.radians(0.4)
    latitudes = np.unique(np.concatenate([
        np.linspace(0.0, np.pi, 25), [pupil_angle - edge, pupil_angle + edge, iris_angle - edge, iris_angle + edge],
        np.linspace(0.0, iris_angle + edge, 8)]))
    latitudes = latitudes[::-1]  # from the back pole to the front one: faces wind outward
    sphere = trimesh.creation.revolve(np.column_stack([np.sin(latitudes), np.cos(latitudes)]), sections=sections)
    unit = np.asarray(sphere.vertices)
    angle = np.arccos(np.clip(unit[:, 2], -1.0, 1.0))
    rim = np.clip((angle - pupil_angle) / max(iris_angle - pupil_angle, 1e-9), 0.0, 1.0)[:, None] ** 2
    iris = (1.0 - rim) * np.asarray(IRIS_COLOR) + rim * np.asarray(IRIS_RIM_COLOR)
    colors = np.where((angle < pupil_angle)[:, None], PUPIL_COLOR,
                      np.where((angle < iris_angle)[:, None], iris, SCLERA_COLOR))
    colors = colors * (1.0 - LID_SHADOW * np.clip((unit[:, 1] - 0.15) / 0.6, 0.0, 1.0))[:, None]
    # toward the eye's corners the white dims and warms (the lids' shade, the vessels near the caruncle)
    side = np.clip((np.abs(unit[:, 0]) - 0.45) / 0.4, 0.0, 1.0)[:, None]
    colors = np.where((angle < iris_angle)[:, None], colors, colors * (1.0 - side * (1.0 - np.asarray(SCLERA_CORNER))))
    # at the inner corner (toward the nose, -x for an eye at x > 0) the pink caruncle
    nasal = -np.sign(center[0]) * unit[:, 0] if center[0] != 0 else np.zeros(len(unit))
    pink = np.clip((nasal - 0.38) / 0.22, 0.0, 1.0)[:, None] ** 2
    colors = np.where((angle < iris_angle)[:, None], colors, (1.0 - pink) * colors + pink * np.asarray(CARUNCLE_COLOR))
    if cornea is not None:
        unit = _cornea(unit, iris_angle + 2 * edge, cornea)
    return unit * radius + center, np.asarray(sphere.faces), colors


def bowl(center, radii, subdivisions=3):
    """Back half of an ellipsoid, open toward +z and wound to face its inside."""
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    unit, faces = np.asarray(sphere.vertices), np.asarray(sphere.faces)
    keep = (unit[faces][:, :, 2] <= 1e-9).all(axis=1)
    used, remap = np.unique(faces[keep], return_inverse=True)
    inside_faces = remap.reshape(-1, 3)[:, ::-1]
    return unit[used] * np.asarray(radii) + center, inside_faces


def given_eyeball(face, side: str):
    """(centre (3,), radius) of the face's own eyeball on `side` (Face.eyeballs), or None."""
    eyeballs = getattr(face, "eyeballs", None) or {}
    if side not in eyeballs:
        return None
    center, radius = eyeballs[side]
    center, radius = np.asarray(center, dtype=np.float64).reshape(3), float(radius)
    return (center, radius) if radius > 0 and np.isfinite(center).all() else None


def eye_parts(face, side: str) -> list[StaticPart]:
    """Eyeball and dark socket of one eye: where Face.eyeballs puts it (iris facing +z, radius
    GIVEN_IRIS_RADIUS x the corner-to-corner width), else behind the opening, sized from the
    corners and lids."""
    given = given_eyeball(face, side)
    if given is not None:
        center, radius = given
        corners = [f"eye_inner_corner_{side}", f"eye_outer_corner_{side}"]
        width = (np.linalg.norm(_point(face, corners[1]) - _point(face, corners[0])) if _has(face, *corners)
                 else 1.4 * radius)
        vertices, faces, colors = eyeball(center, radius,
                                          iris_angle=np.arcsin(min(GIVEN_IRIS_RADIUS * width / radius, 0.9)),
                                          pupil_angle=np.arcsin(min(GIVEN_PUPIL_RADIUS * width / radius, 0.5)))
        socket_v, socket_f = bowl(center - np.array([0.0, 0.0, 0.1 * radius]), (1.2 * radius, 1.2 * radius, 1.15 * radius))
        return [StaticPart(f"eyeball_{side}", vertices, faces, colors, roughness=0.25, material=EYEBALL_MATERIAL),
                StaticPart(f"socket_{side}", socket_v, socket_f,
                           np.tile(SOCKET_COLOR, (len(socket_v), 1)), roughness=0.9)]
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
    vertices[:, 2] -= vertices[:, 2].max() - (eye_center[2] + radius)  # the cornea's bulge stays behind the lids
    socket_center = np.array([center[0], center[1], min(inner[2], outer[2]) - 0.05 * width])
    socket_v, socket_f = bowl(socket_center, (0.75 * width, 1.0 * width, 1.1 * radius))
    return [StaticPart(f"eyeball_{side}", vertices, faces, colors, roughness=0.25, material=EYEBALL_MATERIAL),
            StaticPart(f"socket_{side}", socket_v, socket_f,
                       np.tile(SOCKET_COLOR, (len(socket_v), 1)), roughness=0.9)]


def mouth_part(face) -> list[StaticPart]:
    """Dark bag behind the lips, deep and tall enough for an open jaw (none where the face has its
    own mouth cavity, part "mouth_inner")."""
    names = ["mouth_corner_left", "mouth_corner_right", "upper_lip_center", "lower_lip_center"]
    if not _has(face, *names) or len(getattr(face, "parts", {}).get("mouth_inner", ())) > 0:
        return []
    left, right, upper, lower = (_point(face, n) for n in names)
    width = np.linalg.norm(left - right)
    center_x = (left[0] + right[0]) / 2
    center_y = (upper[1] + lower[1]) / 2 - 0.15 * width
    rim_z = min(left[2], right[2]) - 0.12 * width
    vertices, faces = bowl(np.array([center_x, center_y, rim_z]), (0.8 * width, 0.9 * width, 0.7 * width))
    return [StaticPart("mouth_bag", vertices, faces, np.tile(MOUTH_COLOR, (len(vertices), 1)), roughness=0.95)]


def layout_face(face, width: int, height: int, view: str = "front", zoom: float = 1.0) -> FaceLayout:
    """Camera, lights and static parts for `face` at rest, for a width x height image.

    The camera frames the head (head_points) from `view` (view.VIEWS) and `zoom` narrows its field
    of view (2 = the head twice as large), its centre moving toward the face's; the lights turn
    with the camera, so every view is lit alike.
    """
    from .view import check_zoom, view_yaw, yaw_rotation

    yaw, zoom = view_yaw(view), check_zoom(zoom)
    camera_pose, z_near, z_far = frame_camera(head_points(face), width / height, yaw=yaw)
    if zoom > 1 and _has(face, "chin", "eye_center_left", "eye_center_right"):
        # zooming in moves the view's centre from the head's toward the face's (eyes to chin),
        # all the way at zoom 2
        middle = (_point(face, "eye_center_left") + _point(face, "eye_center_right")) / 4 + _point(face, "chin") / 2
        offset = middle - camera_pose[:3, 3]
        right, up = camera_pose[:3, 0], camera_pose[:3, 1]
        camera_pose[:3, 3] += (right * (right @ offset) + up * (up @ offset)) * min(1.0, 2.0 * (1.0 - 1.0 / zoom))
    rotation = yaw_rotation(yaw)
    target = camera_pose[:3, 3] - camera_pose[:3, 2]
    light_poses = [look_along(rotation @ np.asarray(direction), target) for direction, _, _ in LIGHTS]
    parts = eye_parts(face, "left") + eye_parts(face, "right") + mouth_part(face)
    given = [given_eyeball(face, side) for side in ("left", "right")]
    push = min((g[1] for g in given if g is not None), default=0.0)
    y_fov = float(2.0 * np.arctan(np.tan(Y_FOV / 2) / zoom))
    return FaceLayout(camera_pose, y_fov, z_near, z_far, light_poses, parts, parts_depth_push=push)


@dataclass
class FaceScene:
    """A pyrender scene for one face and the primitive whose vertices change every frame."""

    scene: object
    skin: object
    layout: FaceLayout
    materials: dict = field(default_factory=dict)  # mesh name -> (N, 4) per-vertex material, or None


def _part_key(name: str) -> str | None:
    """The PART_MATERIALS entry of a Face.parts name ("brow_left" -> "brow"), or None (skin)."""
    for key in PART_MATERIALS:
        if name == key or name.startswith(key + "_"):
            return key
    return None


def _part_weights(face) -> list[tuple[str, np.ndarray]]:
    """[(PART_MATERIALS key, per-vertex weight 0..1)] of the face's coloured parts; soft-edged parts
    are blurred LIP_SMOOTHING rounds over the mesh, the others keep hard edges."""
    found: dict[str, np.ndarray] = {}
    given = getattr(face, "part_weights", None) or {}
    smooth = set()  # keys whose weight the face gives per vertex (not blurred)
    for name, triangles in (getattr(face, "parts", None) or {}).items():
        key = _part_key(name)
        triangles = np.asarray(triangles, dtype=np.int64).ravel()
        if key is None or len(triangles) == 0:
            continue
        weight = found.setdefault(key, np.zeros(len(face.vertices)))
        if name in given:
            np.maximum(weight, np.clip(given[name], 0.0, 1.0), out=weight)
            smooth.add(key)
        else:
            weight[np.unique(face.faces[triangles])] = 1.0
    if not found:
        return []
    from .normals import face_incidence

    incidence = face_incidence(face.faces, len(face.vertices))
    degree = np.maximum(np.asarray(incidence.sum(axis=1)).ravel(), 1)
    out = []
    for key, weight in found.items():
        if key in SOFT_EDGED and key not in smooth:
            for _ in range(LIP_SMOOTHING):
                weight = (incidence @ (incidence.T @ weight / 3.0)) / degree
        out.append((key, weight))
    return out


def _blend(weights, skin_value, part_values) -> np.ndarray:
    """Per-vertex mix of the skin's value and each part's by weight (weights above 1 in total share)."""
    stack = np.stack([w for _, w in weights], axis=1)  # (N, P)
    total = stack.sum(axis=1, keepdims=True)
    stack = stack / np.maximum(total, 1.0)
    skin = 1.0 - stack.sum(axis=1, keepdims=True)
    return skin * np.asarray(skin_value) + stack @ np.asarray(part_values)


def skin_tone(face) -> np.ndarray | None:
    """(N, 3) multipliers of SKIN_COLOR: flushed cheeks and nose, a faint beard shadow
    (SKIN_ZONES, Gaussian falloff in eye widths), or None without the landmarks."""
    corners = ("eye_inner_corner_left", "eye_outer_corner_left")
    if not _has(face, *corners) or not any(_has(face, *names) for names, _, _ in SKIN_ZONES):
        return None
    width = np.linalg.norm(_point(face, corners[1]) - _point(face, corners[0]))
    tone = np.ones((len(face.vertices), 3))
    for names, radius, tint in SKIN_ZONES:
        for name in names:
            if name in face.landmarks:
                weight = np.exp(-np.sum((face.vertices - _point(face, name)) ** 2, axis=1) / (2 * (radius * width) ** 2))
                tone *= 1.0 + weight[:, None] * (np.asarray(tint) - 1.0)
    return tone


def skin_mottle(face) -> np.ndarray:
    """(N, 3) multipliers around 1: blotches of a little more or less blood under the skin (a few
    incommensurate waves over the rest shape, about an eye width across), so the skin is not an
    even wax; 1 everywhere on a face without the eye corners."""
    corners = ("eye_inner_corner_left", "eye_outer_corner_left")
    if not _has(face, *corners):
        return np.ones((len(face.vertices), 3))
    scale = 2.0 * np.pi / np.linalg.norm(_point(face, corners[1]) - _point(face, corners[0]))
    p = face.vertices * scale
    wave = (np.sin(1.3 * p[:, 0] + 0.7 * p[:, 1] + 0.3 * p[:, 2]) * np.sin(0.9 * p[:, 1] - 1.1 * p[:, 2] + 1.7)
            + 0.6 * np.sin(2.9 * p[:, 0] - 2.3 * p[:, 1] + 1.9 * p[:, 2] + 0.4)
            + 0.4 * np.sin(-4.7 * p[:, 0] + 3.1 * p[:, 1] + 5.3 * p[:, 2] + 2.2)) / 2.0
    return 1.0 + wave[:, None] * np.asarray(SKIN_MOTTLE)


def hair_streaks(face) -> np.ndarray:
    """(N, 1) brightness of the hair colour: streaks combed back from the hairline, over the top and
    down the sides to the nape (a few incommensurate waves of the angle phi round the front-back
    axis through a point below the nape: lines of constant phi run back over the top and slope
    down the sides toward the nape, as hair is combed). They fade near that point (they would crowd
    there). (Waves of x alone drew rings round the ear in profile; round the vertical axis, a
    pinched point at the crown.)"""
    v = face.vertices
    hair = np.unique(np.asarray(face.faces)[face.parts["hair"]]) if "hair" in (getattr(face, "parts", None) or {}) \
        else np.arange(len(v))
    height = max(float(np.ptp(v[:, 1])), 1e-9)
    centre_x = float(v[:, 0].mean())
    below = float(v[hair, 1].min()) - 0.1 * height  # the axis lies below the hair
    reach = float(v[hair, 1].max()) - below  # top of the hair over the axis: phi x reach ~ arc length on top
    dx, dy = v[:, 0] - centre_x, v[:, 1] - below
    phi = np.arctan2(dx, dy) * reach / (0.5 * height)  # ~ x over half the height, on top
    wave = (np.sin(37.0 * phi) + 0.6 * np.sin(91.0 * phi + 1.3) + 0.4 * np.sin(173.0 * phi + 0.7))
    fade = np.clip((np.hypot(dx, dy) / height - 0.2) / 0.2, 0.0, 1.0)
    fade = fade * fade * (3.0 - 2.0 * fade)
    return (1.0 + HAIR_STREAKS * fade * wave / 2.0)[:, None]


def _blend_each(weights, skin_value, part_values) -> np.ndarray:
    """_blend with per-vertex part values: each of `part_values` is (3,) or (N, 3)."""
    stack = np.stack([w for _, w in weights], axis=1)
    stack = stack / np.maximum(stack.sum(axis=1, keepdims=True), 1.0)
    out = (1.0 - stack.sum(axis=1, keepdims=True)) * np.asarray(skin_value)
    for k, value in enumerate(part_values):
        out = out + stack[:, k:k + 1] * np.asarray(value)
    return out


def skin_colors(face) -> np.ndarray | None:
    """Per-vertex RGBA multipliers of the skin colour: its tone (skin_tone) and face.parts (lips,
    brows, lashes, hair, teeth, tongue, mouth cavity: PART_MATERIALS); None when neither applies."""
    weights, tone = _part_weights(face), skin_tone(face)
    if not weights and tone is None:
        return None
    skin = np.asarray(SKIN_COLOR) * (1.0 if tone is None else tone * skin_mottle(face))
    if weights:
        colors = [PART_MATERIALS[key][0] * (hair_streaks(face) if key == "hair" else np.ones((1, 1)))
                  for key, _ in weights]
        rgb = _blend_each(weights, skin, colors) / np.asarray(SKIN_COLOR)
    else:
        rgb = skin / np.asarray(SKIN_COLOR)
    return np.hstack([rgb, np.ones((len(rgb), 1))])


def skin_materials(face) -> np.ndarray | None:
    """Per-vertex (roughness, specular, scatter, direct light) of the skin mesh, or None (all skin)."""
    weights = _part_weights(face)
    if not weights:
        return None
    return _blend(weights, SKIN_MATERIAL, [PART_MATERIALS[key][1] for key, _ in weights])


def closed_head(face) -> bool:
    """True for a head whose skin closes over the mouth (part "mouth_inner", wound outward): its
    back faces never show, so the renderer culls them (about a third off the draw)."""
    return len((getattr(face, "parts", None) or {}).get("mouth_inner", ())) > 0


def skin_material(double_sided: bool = True):
    """Warm, fairly rough, non-metallic skin; double-sided for open masks, so lip insides never
    show the background (closed_head faces cull their back faces instead)."""
    import pyrender

    return pyrender.MetallicRoughnessMaterial(
        baseColorFactor=(*SKIN_COLOR, 1.0), metallicFactor=0.0, roughnessFactor=SKIN_ROUGHNESS,
        doubleSided=double_sided, name="skin")


def merge_parts(parts: list[StaticPart]) -> StaticPart:
    """All static parts as one mesh, so they cost a single draw call."""
    offsets = np.cumsum([0] + [len(p.vertices) for p in parts])[:-1]
    return StaticPart("static_parts", np.vstack([p.vertices for p in parts]),
                      np.vstack([p.faces + o for p, o in zip(parts, offsets)]),
                      np.vstack([p.colors for p in parts]),
                      roughness=float(np.mean([p.roughness for p in parts])))


def part_materials(parts: list[StaticPart]) -> np.ndarray:
    """Per-vertex materials of merge_parts(parts), in the same vertex order."""
    return np.vstack([np.tile(np.asarray(p.material, dtype=np.float64), (len(p.vertices), 1)) for p in parts])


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


def build_scene(face, width: int, height: int, vertices=None, normals=None, parts: bool = True,
                view: str = "front", zoom: float = 1.0) -> FaceScene:
    """pyrender.Scene with the skin (from `vertices`, default the rest pose), lights, camera (from
    `view`, `zoom`: layout_face) and, if `parts`, the eyeballs and the mouth bag."""
    import pyrender

    from .normals import VertexNormals

    vertices = face.vertices if vertices is None else np.asarray(vertices)
    if normals is None:
        normals = VertexNormals(face.faces, len(face.vertices))(vertices)
    layout = layout_face(face, width, height, view=view, zoom=zoom)
    materials = {"skin": skin_materials(face)}
    scene = pyrender.Scene(bg_color=(*BACKGROUND, 1.0), ambient_light=AMBIENT, name=face.name)
    skin = pyrender.Primitive(positions=vertices, normals=normals, indices=face.faces,
                              color_0=skin_colors(face), material=skin_material(not closed_head(face)), mode=4)
    scene.add(pyrender.Mesh([skin], name="skin"))
    if parts and layout.parts:
        scene.add(pyrender.Mesh([_part_primitive(merge_parts(layout.parts))], name="static_parts"))
        materials["static_parts"] = part_materials(layout.parts)
    for pose, (_, color, intensity) in zip(layout.light_poses, LIGHTS):
        scene.add(pyrender.DirectionalLight(color=color, intensity=intensity), pose=pose)
    camera = pyrender.PerspectiveCamera(yfov=layout.y_fov, aspectRatio=width / height,
                                        znear=layout.z_near, zfar=layout.z_far)
    scene.add(camera, pose=layout.camera_pose)
    return FaceScene(scene, skin, layout, materials)
