"""A slow, obviously-correct glTF 2.0 reader for the tests: the file's JSON
and binary data by the specification (no glTF library), and every node's
world matrix at each keyframe of the first animation, composed as 4 x 4
matrices T R S from the root down."""

import base64
import json
import pathlib
import struct

import numpy as np

_DTYPES = {5126: "<f4", 5125: "<u4", 5123: "<u2", 5121: "u1"}
_WIDTH = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}


class Gltf:
    def __init__(self, path):
        raw = pathlib.Path(path).read_bytes()
        if raw[:4] == b"glTF":
            version, length = struct.unpack("<II", raw[4:12])
            assert version == 2 and length == len(raw), (version, length, len(raw))
            n, kind = struct.unpack("<II", raw[12:20])
            assert kind == 0x4E4F534A  # "JSON"
            self.json = json.loads(raw[20:20 + n])
            m, kind = struct.unpack("<II", raw[20 + n:28 + n])
            assert kind == 0x004E4942  # "BIN\0"
            self.bin = raw[28 + n:28 + n + m]
        else:
            self.json = json.loads(raw)
            uri = self.json["buffers"][0]["uri"]
            header, data = uri.split(",", 1)
            assert header == "data:application/octet-stream;base64"
            self.bin = base64.b64decode(data)
        assert len(self.bin) >= self.json["buffers"][0]["byteLength"]

    def accessor(self, i) -> np.ndarray:
        a = self.json["accessors"][i]
        view = self.json["bufferViews"][a["bufferView"]]
        start = view.get("byteOffset", 0) + a.get("byteOffset", 0)
        width = _WIDTH[a["type"]]
        count = a["count"] * width
        values = np.frombuffer(self.bin, dtype=_DTYPES[a["componentType"]], count=count, offset=start)
        return values.reshape(a["count"], width).astype(float)

    def node_index(self, name) -> int:
        return [n.get("name") for n in self.json["nodes"]].index(name)

    def world_matrices(self):
        """(keyframe times [T], world matrices [T, N, 4, 4] of every node)."""
        nodes = self.json["nodes"]
        anim = self.json["animations"][0]
        times = self.accessor(anim["samplers"][0]["input"])[:, 0]
        T = len(times)
        trs = [{"translation": np.tile(n.get("translation", [0, 0, 0]), (T, 1)),
                "rotation": np.tile(n.get("rotation", [0, 0, 0, 1]), (T, 1)),
                "scale": np.tile(n.get("scale", [1, 1, 1]), (T, 1))} for n in nodes]
        for ch in anim["channels"]:
            sampler = anim["samplers"][ch["sampler"]]
            assert np.array_equal(self.accessor(sampler["input"])[:, 0], times)
            trs[ch["target"]["node"]][ch["target"]["path"]] = self.accessor(sampler["output"])
        parent = {c: i for i, n in enumerate(nodes) for c in n.get("children", [])}
        world = np.zeros((T, len(nodes), 4, 4))
        done = set()

        def visit(i):
            if i in done:
                return
            local = np.array([_matrix(trs[i]["translation"][t], trs[i]["rotation"][t], trs[i]["scale"][t])
                              for t in range(T)])
            if i in parent:
                visit(parent[i])
                world[:, i] = world[:, parent[i]] @ local
            else:
                world[:, i] = local
            done.add(i)

        for i in range(len(nodes)):
            visit(i)
        return times, world


def _matrix(t, q, s):
    """T R S of a translation, an (x, y, z, w) unit quaternion and a scale."""
    x, y, z, w = q
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                  [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                  [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    M = np.eye(4)
    M[:3, :3] = R * np.asarray(s)[None, :]
    M[:3, 3] = t
    return M


def joint_positions(path, names) -> np.ndarray:
    """World positions [T, J, 3] of the nodes called ``names`` at each keyframe of a glTF file."""
    g = Gltf(path)
    _, W = g.world_matrices()
    return W[:, [g.node_index(n) for n in names]][..., :3, 3]
