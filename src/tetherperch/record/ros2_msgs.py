"""The ROS 2 message definitions a recording uses, as ``.msg`` text (no ROS install needed).

An MCAP file of the ``ros2`` profile carries each channel's schema as ``ros2msg`` text: the
message's own definition, then every type it uses under a ``MSG: pkg/Type`` line (what
rosbag2 itself writes). Foxglove, PlotJuggler and ``mcap_ros2`` decode the messages from that
text; ``ros2 bag play`` republishes the bytes as the installed types.

Sources (field and constant lines as published; the comments are left out):

- ``std_msgs``, ``geometry_msgs``, ``visualization_msgs``, ``sensor_msgs``:
  ros2/common_interfaces, branch ``jazzy`` (5.3.5, commit 5283bd9);
- ``tf2_msgs``: ros2/geometry2, branch ``jazzy``;
- ``builtin_interfaces``: ros2/rcl_interfaces, branch ``jazzy``.

ROS 2 Jazzy Jalisco (the LTS of May 2024). Humble's and Rolling's definitions of these types
lay out the same fields (Jazzy adds only the constant ``Marker.ARROW_STRIP``), so a recording
plays back as the same messages there too.
"""

from __future__ import annotations

import re

__all__ = ["DEFINITIONS", "DISTRO", "schema_text"]

#: The ROS 2 distribution the definitions are taken from.
DISTRO = "jazzy"

#: ``pkg/msg/Type`` -> its ``.msg`` text.
DEFINITIONS: dict[str, str] = {
    "builtin_interfaces/msg/Time": "int32 sec\nuint32 nanosec\n",
    "builtin_interfaces/msg/Duration": "int32 sec\nuint32 nanosec\n",
    "std_msgs/msg/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "std_msgs/msg/String": "string data\n",
    "std_msgs/msg/ColorRGBA": "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n",
    "std_msgs/msg/MultiArrayDimension": "string label\nuint32 size\nuint32 stride\n",
    "std_msgs/msg/MultiArrayLayout": "MultiArrayDimension[] dim\nuint32 data_offset\n",
    "std_msgs/msg/Float64MultiArray": "MultiArrayLayout layout\nfloat64[] data\n",
    "geometry_msgs/msg/Point": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/msg/Vector3": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/msg/Quaternion": "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
    "geometry_msgs/msg/Pose": "Point position\nQuaternion orientation\n",
    "geometry_msgs/msg/PoseStamped": "std_msgs/Header header\nPose pose\n",
    "geometry_msgs/msg/Twist": "Vector3 linear\nVector3 angular\n",
    "geometry_msgs/msg/TwistStamped": "std_msgs/Header header\nTwist twist\n",
    "geometry_msgs/msg/Transform": "Vector3 translation\nQuaternion rotation\n",
    "geometry_msgs/msg/TransformStamped": (
        "std_msgs/Header header\nstring child_frame_id\nTransform transform\n"
    ),
    "tf2_msgs/msg/TFMessage": "geometry_msgs/TransformStamped[] transforms\n",
    "sensor_msgs/msg/CompressedImage": "std_msgs/Header header\nstring format\nuint8[] data\n",
    "visualization_msgs/msg/UVCoordinate": "float32 u\nfloat32 v\n",
    "visualization_msgs/msg/MeshFile": "string filename\nuint8[] data\n",
    "visualization_msgs/msg/Marker": """\
int32 ARROW=0
int32 CUBE=1
int32 SPHERE=2
int32 CYLINDER=3
int32 LINE_STRIP=4
int32 LINE_LIST=5
int32 CUBE_LIST=6
int32 SPHERE_LIST=7
int32 POINTS=8
int32 TEXT_VIEW_FACING=9
int32 MESH_RESOURCE=10
int32 TRIANGLE_LIST=11
int32 ARROW_STRIP=12
int32 ADD=0
int32 MODIFY=0
int32 DELETE=2
int32 DELETEALL=3
std_msgs/Header header
string ns
int32 id
int32 type
int32 action
geometry_msgs/Pose pose
geometry_msgs/Vector3 scale
std_msgs/ColorRGBA color
builtin_interfaces/Duration lifetime
bool frame_locked
geometry_msgs/Point[] points
std_msgs/ColorRGBA[] colors
string texture_resource
sensor_msgs/CompressedImage texture
UVCoordinate[] uv_coordinates
string text
string mesh_resource
MeshFile mesh_file
bool mesh_use_embedded_materials
""",
    "visualization_msgs/msg/MarkerArray": "Marker[] markers\n",
}

_INTS = (f"{u}int{b}" for u in ("", "u") for b in (8, 16, 32, 64))
_PRIMITIVES = frozenset(("bool", "byte", "char", "float32", "float64", "string", "wstring", *_INTS))
_SEPARATOR = "=" * 80


def _field_types(name: str) -> list[str]:
    """The ``pkg/msg/Type`` names of the non-primitive fields of ``name``, in order."""
    pkg = name.split("/")[0]
    out = []
    for line in DEFINITIONS[name].splitlines():
        typ = line.split()[0]
        if "=" in line.split(maxsplit=1)[1]:  # a constant
            continue
        typ = re.sub(r"\[.*\]$", "", typ)
        if typ in _PRIMITIVES:
            continue
        p, _, t = typ.rpartition("/")
        out.append(f"{p or pkg}/msg/{t}")
    return out


def _dependencies(name: str) -> list[str]:
    """Every type ``name`` uses, directly or not, each once, in first-use order."""
    seen: list[str] = []

    def visit(n: str) -> None:
        for dep in _field_types(n):
            if dep not in seen:
                seen.append(dep)
                visit(dep)

    visit(name)
    return seen


def schema_text(name: str) -> str:
    """The ``ros2msg`` schema of ``pkg/msg/Type``: its definition, then each type it uses.

    Raises:
        KeyError: a type not in :data:`DEFINITIONS`.
    """
    parts = [DEFINITIONS[name]]
    for dep in _dependencies(name):
        pkg, _, typ = dep.split("/")
        parts.append(f"{_SEPARATOR}\nMSG: {pkg}/{typ}\n{DEFINITIONS[dep]}")
    return "\n".join(parts)
