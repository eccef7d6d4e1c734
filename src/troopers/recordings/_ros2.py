"""ROS 2 message definitions and a small CDR encoder for the messages a recording writes.

The generic encoder of ``mcap_ros2`` writes arrays one element at a time; an occupancy grid of a
large map has millions of cells, so the few message types used here are encoded with numpy
instead. The byte layout is plain little-endian CDR as ROS 2 middlewares write it (4-byte
encapsulation header, every primitive aligned to its size counted from the end of the header),
and the tests decode every message back with ``mcap_ros2``'s own decoder against the schema
texts below.
"""

from __future__ import annotations

import struct

import numpy as np

__all__ = ["SCHEMAS", "Cdr", "encode"]

_SEP = "=" * 80 + "\n"

_DEFS = {
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec\n",
    "builtin_interfaces/Duration": "int32 sec\nuint32 nanosec\n",
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "std_msgs/ColorRGBA": "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n",
    "std_msgs/String": "string data\n",
    "std_msgs/Float64": "float64 data\n",
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Quaternion": "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
    "geometry_msgs/Pose": "Point position\nQuaternion orientation\n",
    "geometry_msgs/PoseStamped": "std_msgs/Header header\nPose pose\n",
    "geometry_msgs/PoseArray": "std_msgs/Header header\nPose[] poses\n",
    "nav_msgs/MapMetaData": ("builtin_interfaces/Time map_load_time\nfloat32 resolution\nuint32 width\n"
                             "uint32 height\ngeometry_msgs/Pose origin\n"),
    "nav_msgs/OccupancyGrid": "std_msgs/Header header\nMapMetaData info\nint8[] data\n",
    "nav_msgs/Path": "std_msgs/Header header\ngeometry_msgs/PoseStamped[] poses\n",
    "map_msgs/OccupancyGridUpdate": ("std_msgs/Header header\nint32 x\nint32 y\nuint32 width\nuint32 height\n"
                                     "int8[] data\n"),
    "sensor_msgs/PointField": ("uint8 INT8=1\nuint8 UINT8=2\nuint8 INT16=3\nuint8 UINT16=4\nuint8 INT32=5\n"
                               "uint8 UINT32=6\nuint8 FLOAT32=7\nuint8 FLOAT64=8\n"
                               "string name\nuint32 offset\nuint8 datatype\nuint32 count\n"),
    "sensor_msgs/PointCloud2": ("std_msgs/Header header\nuint32 height\nuint32 width\nPointField[] fields\n"
                                "bool is_bigendian\nuint32 point_step\nuint32 row_step\nuint8[] data\nbool is_dense\n"),
    "sensor_msgs/CompressedImage": "std_msgs/Header header\nstring format\nuint8[] data\n",
    "visualization_msgs/UVCoordinate": "float32 u\nfloat32 v\n",
    "visualization_msgs/MeshFile": "string filename\nuint8[] data\n",
    "visualization_msgs/Marker": (
        "int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\nint32 LINE_STRIP=4\nint32 LINE_LIST=5\n"
        "int32 CUBE_LIST=6\nint32 SPHERE_LIST=7\nint32 POINTS=8\nint32 TEXT_VIEW_FACING=9\nint32 MESH_RESOURCE=10\n"
        "int32 TRIANGLE_LIST=11\nint32 ADD=0\nint32 MODIFY=0\nint32 DELETE=2\nint32 DELETEALL=3\n"
        "std_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\ngeometry_msgs/Pose pose\n"
        "geometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\nbuiltin_interfaces/Duration lifetime\n"
        "bool frame_locked\ngeometry_msgs/Point[] points\nstd_msgs/ColorRGBA[] colors\nstring texture_resource\n"
        "sensor_msgs/CompressedImage texture\nUVCoordinate[] uv_coordinates\nstring text\nstring mesh_resource\n"
        "MeshFile mesh_file\nbool mesh_use_embedded_materials\n"),
    "visualization_msgs/MarkerArray": "Marker[] markers\n",
}

_DEPS = {
    "std_msgs/Header": ["builtin_interfaces/Time"],
    "geometry_msgs/Pose": ["geometry_msgs/Point", "geometry_msgs/Quaternion"],
    "geometry_msgs/PoseStamped": ["std_msgs/Header", "geometry_msgs/Pose"],
    "geometry_msgs/PoseArray": ["std_msgs/Header", "geometry_msgs/Pose"],
    "nav_msgs/MapMetaData": ["builtin_interfaces/Time", "geometry_msgs/Pose"],
    "nav_msgs/OccupancyGrid": ["std_msgs/Header", "nav_msgs/MapMetaData"],
    "nav_msgs/Path": ["std_msgs/Header", "geometry_msgs/PoseStamped"],
    "map_msgs/OccupancyGridUpdate": ["std_msgs/Header"],
    "sensor_msgs/PointCloud2": ["std_msgs/Header", "sensor_msgs/PointField"],
    "sensor_msgs/CompressedImage": ["std_msgs/Header"],
    "visualization_msgs/Marker": ["std_msgs/Header", "geometry_msgs/Pose", "geometry_msgs/Vector3",
                                  "std_msgs/ColorRGBA", "builtin_interfaces/Duration", "geometry_msgs/Point",
                                  "sensor_msgs/CompressedImage", "visualization_msgs/UVCoordinate",
                                  "visualization_msgs/MeshFile"],
    "visualization_msgs/MarkerArray": ["visualization_msgs/Marker"],
}


def _closure(name: str) -> list[str]:
    out: list[str] = []

    def visit(n: str) -> None:
        for d in _DEPS.get(n, []):
            if d not in out:
                out.append(d)
                visit(d)

    visit(name)
    return out


def _schema_text(name: str) -> str:
    """The ``ros2msg`` text of ``name``: its definition, then each dependency after a separator."""
    parts = [_DEFS[name]]
    parts += [f"{_SEP}MSG: {d}\n{_DEFS[d]}" for d in _closure(name)]
    return "".join(parts)


#: ROS 2 type name (``pkg/msg/Type``) -> schema text, for every type a recording writes.
SCHEMAS = {n.replace("/", "/msg/"): _schema_text(n) for n in
           ("nav_msgs/OccupancyGrid", "map_msgs/OccupancyGridUpdate", "geometry_msgs/PoseArray",
            "geometry_msgs/PoseStamped", "nav_msgs/Path", "std_msgs/String", "std_msgs/Float64",
            "visualization_msgs/MarkerArray", "sensor_msgs/PointCloud2")}


class Cdr:
    """An append-only little-endian CDR buffer (alignment counted after the 4-byte header)."""

    __slots__ = ("parts", "n")

    def __init__(self) -> None:
        self.parts: list[bytes] = [b"\x00\x01\x00\x00"]
        self.n = 0

    def _align(self, size: int) -> None:
        pad = (-self.n) % size
        if pad:
            self.parts.append(b"\x00" * pad)
            self.n += pad

    def raw(self, fmt: str, size: int, *values) -> None:
        self._align(size)
        data = struct.pack("<" + fmt, *values)
        self.parts.append(data)
        self.n += len(data)

    def u8(self, v: int) -> None:
        self.parts.append(bytes((v & 0xFF,)))
        self.n += 1

    def i32(self, v: int) -> None:
        self.raw("i", 4, v)

    def u32(self, v: int) -> None:
        self.raw("I", 4, v)

    def f32s(self, *v: float) -> None:
        self.raw(f"{len(v)}f", 4, *v)

    def f64s(self, *v: float) -> None:
        self.raw(f"{len(v)}d", 8, *v)

    def string(self, s: str) -> None:
        data = s.encode("utf-8") + b"\x00"
        self.u32(len(data))
        self.parts.append(data)
        self.n += len(data)

    def array(self, a: np.ndarray, align: int, count: bool = True) -> None:
        """A sequence of primitives (``count``: with its uint32 length) from a contiguous array."""
        a = np.ascontiguousarray(a)
        if count:
            self.u32(a.shape[0] if a.ndim else a.size)
        if a.size:
            self._align(align)
            data = a.tobytes()
            self.parts.append(data)
            self.n += len(data)

    def header(self, stamp_ns: int, frame: str) -> None:
        self.i32(stamp_ns // 1_000_000_000)
        self.u32(stamp_ns % 1_000_000_000)
        self.string(frame)

    def pose(self, x: float, y: float, z: float = 0.0, qz: float = 0.0, qw: float = 1.0) -> None:
        self.f64s(x, y, z, 0.0, 0.0, qz, qw)

    def bytes(self) -> bytes:
        return b"".join(self.parts)


def _poses_block(xy: np.ndarray, heading: np.ndarray | None = None) -> np.ndarray:
    """``(n, 7)`` float64 rows x, y, z, qx, qy, qz, qw: the orientation a turn by ``heading``
    (radians) about z, or none."""
    out = np.zeros((len(xy), 7))
    out[:, :2] = xy
    if heading is None:
        out[:, 6] = 1.0
    else:
        out[:, 5] = np.sin(0.5 * heading)
        out[:, 6] = np.cos(0.5 * heading)
    return out


class encode:  # noqa: N801 - a namespace of encoders
    """Encoders: each returns the CDR bytes of one message."""

    @staticmethod
    def occupancy_grid(stamp_ns: int, frame: str, known: np.ndarray, resolution: float,
                       origin: tuple[float, float]) -> bytes:
        """``nav_msgs/OccupancyGrid`` of a troopers map (-1 / 0 / 1, row 0 at the bottom)."""
        h, w = known.shape
        b = Cdr()
        b.header(stamp_ns, frame)
        b.i32(0), b.u32(0)  # map_load_time
        b.f32s(resolution)
        b.u32(w), b.u32(h)
        b.pose(origin[0], origin[1])
        b.array(to_ros_cells(known).ravel(), 1)
        return b.bytes()

    @staticmethod
    def grid_update(stamp_ns: int, frame: str, r0: int, c0: int, block: np.ndarray) -> bytes:
        """``map_msgs/OccupancyGridUpdate`` of the rows ``r0..`` and columns ``c0..`` in ``block``."""
        h, w = block.shape
        b = Cdr()
        b.header(stamp_ns, frame)
        b.i32(c0), b.i32(r0), b.u32(w), b.u32(h)
        b.array(to_ros_cells(block).ravel(), 1)
        return b.bytes()

    @staticmethod
    def pose_array(stamp_ns: int, frame: str, xy: np.ndarray, heading: np.ndarray | None = None) -> bytes:
        b = Cdr()
        b.header(stamp_ns, frame)
        b.u32(len(xy))
        if len(xy):
            b.array(_poses_block(xy, heading), 8, count=False)
        return b.bytes()

    @staticmethod
    def pose_stamped(stamp_ns: int, frame: str, x: float, y: float) -> bytes:
        b = Cdr()
        b.header(stamp_ns, frame)
        b.pose(x, y)
        return b.bytes()

    @staticmethod
    def path(stamp_ns: int, frame: str, xy: np.ndarray, stamps_ns: np.ndarray) -> bytes:
        """``nav_msgs/Path``; each pose carries its own stamp."""
        b = Cdr()
        b.header(stamp_ns, frame)
        b.u32(len(xy))
        for (x, y), s in zip(xy.tolist(), stamps_ns.tolist()):
            b.header(int(s), frame)
            b.pose(x, y)
        return b.bytes()

    @staticmethod
    def string(text: str) -> bytes:
        b = Cdr()
        b.string(text)
        return b.bytes()

    @staticmethod
    def float64(v: float) -> bytes:
        b = Cdr()
        b.f64s(float(v))
        return b.bytes()

    @staticmethod
    def marker_array(markers: list[dict]) -> bytes:
        """``visualization_msgs/MarkerArray``; each marker a dict with ``stamp_ns``, ``frame``,
        ``ns``, ``id``, ``type``, ``action``, ``scale`` (3), ``color`` (4), ``points`` (k, 2 or 3)
        and optional ``colors`` (k, 4)."""
        b = Cdr()
        b.u32(len(markers))
        for m in markers:
            b.header(m["stamp_ns"], m["frame"])
            b.string(m["ns"])
            b.i32(m["id"]), b.i32(m["type"]), b.i32(m.get("action", 0))
            b.pose(0.0, 0.0)
            b.f64s(*m.get("scale", (1.0, 1.0, 1.0)))
            b.f32s(*m.get("color", (1.0, 1.0, 1.0, 1.0)))
            b.i32(0), b.u32(0)  # lifetime: forever
            b.u8(0)  # frame_locked
            pts = np.asarray(m.get("points", np.empty((0, 3))), dtype=np.float64)
            pts = pts.reshape(-1, pts.shape[-1] if pts.ndim == 2 else 3)
            if pts.shape[1] == 2:
                pts = np.column_stack([pts, np.zeros(len(pts))])
            b.u32(len(pts))
            if len(pts):
                b.array(pts, 8, count=False)
            colors = np.asarray(m.get("colors", np.empty((0, 4))), dtype=np.float32).reshape(-1, 4)
            b.u32(len(colors))
            if len(colors):
                b.array(colors, 4, count=False)
            b.string("")  # texture_resource
            b.header(0, ""), b.string(""), b.u32(0)  # texture (CompressedImage)
            b.u32(0)  # uv_coordinates
            b.string(m.get("text", ""))
            b.string("")  # mesh_resource
            b.string(""), b.u32(0)  # mesh_file
            b.u8(0)  # mesh_use_embedded_materials
        return b.bytes()

    @staticmethod
    def point_cloud(stamp_ns: int, frame: str, xyz_team: np.ndarray) -> bytes:
        """``sensor_msgs/PointCloud2`` with float32 fields x, y, z, team (one row per point)."""
        pts = np.ascontiguousarray(xyz_team, dtype=np.float32).reshape(-1, 4)
        b = Cdr()
        b.header(stamp_ns, frame)
        b.u32(1), b.u32(len(pts))
        b.u32(4)
        for k, name in enumerate(("x", "y", "z", "team")):
            b.string(name), b.u32(4 * k), b.u8(7), b.u32(1)
        b.u8(0)  # is_bigendian
        b.u32(16), b.u32(16 * len(pts))
        b.array(pts.view(np.uint8).ravel(), 1)
        b.u8(1)  # is_dense
        return b.bytes()


def to_ros_cells(known: np.ndarray) -> np.ndarray:
    """troopers cells (-1 unknown, 0 free, 1 occupied) -> ROS values (-1, 0, 100), ``int8``."""
    return np.where(known > 0, np.int8(100), known).astype(np.int8, copy=False)
