"""Export a chosen light set: plain JSON, and glTF 2.0 with ``KHR_lights_punctual``.

glTF lights shine down their node's local −Z; a node's rotation quaternion turns −Z onto
the light's aim direction. glTF's point/spot intensity is in candela with an
inverse-square law, so a light of intensity I (irradiance at the reference distance r0)
exports as I · r0² cd; the falloff law, the area size and the original type go in the
light's ``extras``. glTF has no area lights: they export as spot lights with a 90° half
angle (a cosine emitter's hemisphere), marked ``extras.kind = "area"``.
"""
from __future__ import annotations

import json

import numpy as np

__all__ = ["export_lights", "light_records", "quat_from_minus_z"]


def quat_from_minus_z(d) -> list[float]:
    """Unit quaternion ``[x, y, z, w]`` rotating (0, 0, −1) onto unit vector ``d``."""
    a = np.array([0.0, 0.0, -1.0])
    d = np.asarray(d, float) / np.linalg.norm(d)
    c = float(a @ d)
    if c < -1 + 1e-12:  # opposite: 180° about x
        return [1.0, 0.0, 0.0, 0.0]
    axis = np.cross(a, d)
    q = np.array([*axis, 1.0 + c])
    return (q / np.linalg.norm(q)).tolist()


def light_records(system, X, intensities=None, colours=None) -> list[dict]:
    """One plain dict per light: position, direction, type, intensity, colour."""
    X = np.atleast_2d(np.asarray(X, float))
    out = []
    for i, x in enumerate(X):
        t = system.types[int(x[6])]
        d = x[3:6] - x[:3]
        d = d / max(np.linalg.norm(d), 1e-300)
        gain = 1.0 if intensities is None else float(intensities[i])
        col = t.colour if colours is None else tuple(colours[i])
        rec = {"input": system.space.to_dicts(x[None])[0], "position": x[:3].tolist(), "direction": d.tolist(), "aim": x[3:6].tolist(), "type": t.name,
               "kind": t.kind, "shadows": t.shadows, "falloff": t.falloff, "intensity": t.intensity * gain,
               "colour": [float(c) for c in col], "reference_distance": system.r0}
        if t.kind == "spot":
            rec.update(beam=t.beam, penumbra=t.penumbra)
        if t.kind == "area":
            rec.update(size=t.size)
        out.append(rec)
    return out


def export_lights(system, X, fmt="json", intensities=None, colours=None, exposure=None) -> tuple[str, bytes]:
    """``(suffix, bytes)`` of the light set ``X`` (``(k, 7)``) in ``fmt`` ("json" or "gltf");
    ``intensities`` (gains) and ``colours`` (linear RGB) per light override the types'."""
    recs = light_records(system, X, intensities, colours)
    if fmt == "json":
        doc = {"system": system.name, "lights": recs}
        if exposure is not None:
            doc["exposure"] = exposure
        return ".json", json.dumps(doc, indent=2).encode()
    if fmt != "gltf":
        raise ValueError(f"{system.name} exports json or gltf, not {fmt!r}")
    import pygltflib as g

    lights, nodes = [], []
    for i, r in enumerate(recs):
        light = {"name": r["type"], "color": r["colour"], "intensity": r["intensity"] * system.r0 ** 2,
                 "extras": {"kind": r["kind"], "falloff": r["falloff"], "shadows": r["shadows"],
                            "reference_distance": system.r0}}
        if r["kind"] == "point":
            light["type"] = "point"
        else:
            light["type"] = "spot"
            if r["kind"] == "spot":
                outer = np.radians(r["beam"] / 2)
                light["spot"] = {"innerConeAngle": float(np.radians(r["beam"] / 2 - r["penumbra"])),
                                 "outerConeAngle": float(outer)}
            else:
                light["spot"] = {"innerConeAngle": 0.0, "outerConeAngle": float(np.pi / 2)}
                light["extras"]["size"] = r["size"]
        lights.append(light)
        nodes.append(g.Node(name=f"light{i}", translation=r["position"], rotation=quat_from_minus_z(r["direction"]),
                            extensions={"KHR_lights_punctual": {"light": i}}))
    cam = system.camera
    fov = 2 * np.arctan(0.5 / cam.fy)
    nodes.append(g.Node(name="camera", camera=0, translation=cam.position.tolist(), rotation=_cam_quat(cam)))
    asset = g.Asset(version="2.0", generator="designgallery")
    if exposure is not None:
        asset.extras = {"exposure": exposure}
    gl = g.GLTF2(asset=asset,
                 scene=0, scenes=[g.Scene(nodes=list(range(len(nodes))))], nodes=nodes,
                 cameras=[g.Camera(type="perspective", perspective=g.Perspective(
                     yfov=float(fov), aspectRatio=float(cam.fy / cam.fx), znear=0.01))],
                 extensionsUsed=["KHR_lights_punctual"],
                 extensions={"KHR_lights_punctual": {"lights": lights}})
    return ".gltf", gl.gltf_to_json().encode()


def _cam_quat(cam) -> list[float]:
    """Quaternion of a glTF camera (looks down −Z, +Y up) matching our camera axes."""
    R = np.column_stack([cam.rotation[:, 0], -cam.rotation[:, 1], -cam.rotation[:, 2]])
    w = np.sqrt(max(0.0, 1 + R[0, 0] + R[1, 1] + R[2, 2])) / 2
    if w < 1e-6:
        from scipy.spatial.transform import Rotation
        return Rotation.from_matrix(R).as_quat().tolist()
    return [(R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w), w]
