"""The stomach phantom as data: a watertight triangle mesh in the world frame, one landmark a face.

Files (written by :meth:`StomachMesh.save`, read by :meth:`StomachMesh.load`): ``NAME.ply``
(binary PLY, float32 vertices [m], world frame: any mesh reader opens it), ``NAME_labels.npy``
(int8 per face, the index into :data:`sim.anatomy.landmarks.LANDMARKS`) and ``NAME.json`` (the
shape parameters, the landmark order, the reference points, the measured statistics).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from sim.anatomy.landmarks import LANDMARKS, Landmark, landmark_index
from sim.anatomy.shape import StomachShape
from sim.errors import ParameterFileError

#: Format version of the metadata file.
FORMAT_VERSION = 1


@dataclass(frozen=True)
class StomachMesh:
    """The phantom (world frame, metres).

    Attributes:
        vertices_m: (n, 3) float vertices.
        faces: (m, 3) int vertex indices, outward normals (counter-clockwise seen from outside).
        face_landmarks: (m,) int8 landmark labels (:func:`sim.anatomy.landmarks.landmark_index`).
        shape: The generator's parameters.
        home_m: A point of the body's lumen on the centreline: where the capsule hovers at home.
        cardia_m: The gastro-oesophageal junction (on the wall).
        pylorus_m: The pyloric canal's entrance (on the centreline).
        plane_normal: Unit normal of the J's plane (anterior side), for measurements.
        stats: Measured figures (:func:`sim.anatomy.stats.measure`), names with their units.
    """

    vertices_m: np.ndarray
    faces: np.ndarray
    face_landmarks: np.ndarray
    shape: StomachShape
    home_m: np.ndarray
    cardia_m: np.ndarray
    pylorus_m: np.ndarray
    plane_normal: np.ndarray
    stats: dict[str, float] = field(default_factory=dict)

    def trimesh(self) -> trimesh.Trimesh:
        """A :class:`trimesh.Trimesh` of the phantom (not processed: faces keep their order)."""
        return trimesh.Trimesh(self.vertices_m, self.faces, process=False)

    def faces_of(self, landmark: Landmark) -> np.ndarray:
        """Indices of the faces labelled ``landmark``."""
        return np.flatnonzero(self.face_landmarks == landmark_index(landmark))

    def landmark_at_faces(self, face_ids: np.ndarray) -> list[Landmark]:
        """The landmarks of the given faces."""
        return [LANDMARKS[int(i)] for i in self.face_landmarks[np.asarray(face_ids)]]

    # -- files --------------------------------------------------------------------------------

    def save(self, directory: str | Path, name: str = "stomach") -> dict[str, Path]:
        """Write ``NAME.ply``, ``NAME_labels.npy``, ``NAME.json`` into ``directory``."""
        out = Path(directory)
        out.mkdir(parents=True, exist_ok=True)
        paths = _paths(out, name)
        mesh = trimesh.Trimesh(self.vertices_m.astype(np.float32), self.faces, process=False)
        paths["mesh"].write_bytes(mesh.export(file_type="ply", encoding="binary"))
        np.save(paths["labels"], self.face_landmarks.astype(np.int8))
        meta = {
            "format": FORMAT_VERSION,
            "frame": "world (the arm's base, z up), metres",
            "landmarks": [str(lm) for lm in LANDMARKS],
            "shape": asdict(self.shape),
            "home_m": self.home_m.tolist(),
            "cardia_m": self.cardia_m.tolist(),
            "pylorus_m": self.pylorus_m.tolist(),
            "plane_normal": self.plane_normal.tolist(),
            "stats": self.stats,
        }
        paths["meta"].write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n")
        return paths

    @classmethod
    def load(cls, directory: str | Path, name: str = "stomach") -> StomachMesh:
        """Read what :meth:`save` wrote; :class:`ParameterFileError` names a missing/bad file."""
        paths = _paths(Path(directory), name)
        for p in paths.values():
            if not p.is_file():
                raise ParameterFileError(str(p), "file not found (run `python -m sim.anatomy`)")
        try:
            meta = json.loads(paths["meta"].read_text())
            mesh = trimesh.load(paths["mesh"], file_type="ply", process=False)
            labels = np.load(paths["labels"])
        except (ValueError, OSError) as exc:
            raise ParameterFileError(
                str(paths["meta"].parent), f"unreadable phantom: {exc}"
            ) from exc
        if meta.get("format") != FORMAT_VERSION or meta.get("landmarks") != [
            str(lm) for lm in LANDMARKS
        ]:
            raise ParameterFileError(str(paths["meta"]), "written by another format version")
        if labels.shape != (len(mesh.faces),):
            raise ParameterFileError(str(paths["labels"]), "one label per face expected")
        return cls(
            vertices_m=np.asarray(mesh.vertices, dtype=float),
            faces=np.asarray(mesh.faces, dtype=np.int64),
            face_landmarks=labels.astype(np.int8),
            shape=StomachShape(**meta["shape"]),
            home_m=np.asarray(meta["home_m"], dtype=float),
            cardia_m=np.asarray(meta["cardia_m"], dtype=float),
            pylorus_m=np.asarray(meta["pylorus_m"], dtype=float),
            plane_normal=np.asarray(meta["plane_normal"], dtype=float),
            stats=dict(meta["stats"]),
        )


def _paths(directory: Path, name: str) -> dict[str, Path]:
    return {
        "mesh": directory / f"{name}.ply",
        "labels": directory / f"{name}_labels.npy",
        "meta": directory / f"{name}.json",
    }
